//! Cases that once broke an invariant, kept as plain tests.

mod common;

use common::{Rng, delaunay};
use meshtag::{ChartKind, Mode, Shape, Step, TagOptions};

/// The options both level-one order cases were found with: robust, exp chart, the seed quad's
/// shape and spacing.
fn seed_quad_options() -> TagOptions {
    TagOptions {
        mode: Mode::Robust,
        chart: ChartKind::Exp,
        shape: Shape::Seed,
        aspect: 0.4,
        angle: 0.0,
        step: Step::Seed,
    }
}

/// A Delaunay mesh where level 1 of a thin seed quad stepped back by 159 degrees.
#[test]
fn delaunay_thin_seed_level_one_is_ordered() {
    let mut rng = Rng(11704353798259479574);
    let mesh = delaunay(600, 1.0, &mut rng);
    let topo = mesh.topology();
    // The fourth draw of `properties.rs::check_tags` for this proptest seed.
    let face = (0..4).map(|_| rng.below(topo.num_faces()) as u32).find(|&f| f == 894).expect("drawn");
    let tag = topo.tag(face, 1, &seed_quad_options()).unwrap();
    for l in 0..=tag.levels_reached {
        let angles: Vec<i32> = tag
            .level(l)
            .iter()
            .map(|&f| {
                let c = tag.chart_centroid(&topo, f);
                c.y.atan2(c.x).to_degrees() as i32
            })
            .collect();
        println!("level {l}: {angles:?}");
    }
    println!("anchors {:?}", tag.anchors.iter().map(|a| a.map(|x| x.chart)).collect::<Vec<_>>());
    tag.check(&topo).unwrap();
}

/// The small Delaunay component of `properties.rs::several_components`, seed 6774210460368968055:
/// level 1 stepped back by 95 degrees.
#[test]
fn several_components_level_one_is_ordered() {
    use common::{jittered_grid, uv_sphere};
    use glam::DVec3;
    let mut rng = Rng(6774210460368968055);
    let mut mesh = jittered_grid(12, 0.5, &mut rng, |_, _| 0.0);
    let mut sphere = uv_sphere(6, 8, 1.5);
    for p in &mut sphere.positions {
        *p += DVec3::new(6.0, 6.0, 3.0);
    }
    mesh.append(&sphere);
    mesh.append(&delaunay(80, 4.0, &mut rng));
    let topo = mesh.topology();
    let face = (0..6).map(|_| rng.below(topo.num_faces()) as u32).find(|&f| f == 452).expect("drawn");
    let tag = topo.tag(face, 1, &seed_quad_options()).unwrap();
    for l in 0..=tag.levels_reached {
        let c: Vec<(i32, f32, f32)> = tag
            .level(l)
            .iter()
            .map(|&f| {
                let c = tag.chart_centroid(&topo, f);
                (c.y.atan2(c.x).to_degrees() as i32, c.x as f32, c.y as f32)
            })
            .collect();
        println!("level {l}: {c:?}");
    }
    println!(
        "anchors {:?}",
        tag.anchors.iter().map(|a| a.map(|x| (x.chart.x as f32, x.chart.y as f32))).collect::<Vec<_>>()
    );
    println!("hit_boundary {}", tag.hit_boundary);
    tag.check(&topo).unwrap();
}

/// Hard-scan tags whose wound UV came out far from conformal (area-weighted sigma1 / sigma2
/// 64, 171, 165, 58 and 1.50) though nothing folded: the local repair of the conformal map's
/// few folds relaxed rim vertices to the mean of their neighbours, which flattens a rim face of
/// two neighbours and cascades into the re-embedding on a circle (the first) or leaves a map
/// squeezed round the repair (the next two); and a fold the relaxation left in a notch of the
/// rim (the fourth) or on a zero-area rim face (the fifth) had the whole region re-embedded.
/// The repair now holds the rim first; its rim rule keeps a rim corner similar to the one in
/// space; what it leaves folded is re-embedded patch by patch; the mean-value re-embedding
/// gives an edge of coincident vertices a weight instead of a NaN. The last (sigma1 / sigma2
/// 3.99): a large region's rim folds, mended a few faces per round, outlasted the relaxation's
/// six rounds, and the region was re-embedded whole; the relaxation now goes on while it gains.
#[test]
fn repaired_wound_uvs_stay_near_conformal_on_hard_scans() {
    use meshtag::synth::{HardScanKind, HardScanOptions, hard_scan};
    for (kind, seed, face, level) in [
        (HardScanKind::Head, 1, 1667, 8),
        (HardScanKind::Head, 2, 10_889, 8),
        (HardScanKind::Face, 3, 8752, 12),
        (HardScanKind::Head, 1, 1667, 9),
        (HardScanKind::Head, 4, 25_031, 4),
        (HardScanKind::Face, 2, 10_002, 16),
    ] {
        let s = hard_scan(&HardScanOptions { seed, kind, target_faces: 30_000, ..Default::default() });
        let topo = meshtag::Topology::new(s.positions, s.offsets, s.corners).expect("valid scan");
        let tag = topo.tag(face, level, &TagOptions::default()).unwrap();
        tag.check(&topo).unwrap();
        let sigma = tag.uv_distortion(&topo);
        println!("{kind:?} {seed} face {face} level {level}: sigma1/sigma2 {sigma:.3}, {:?}", tag.stats.uv);
        assert!(sigma < 1.5 && !tag.stats.uv.global, "{kind:?} {seed} face {face} level {level}: {sigma}");
    }
}
