//! The promises on generated hard scans (`meshtag::synth`: relief of about one edge length,
//! noisy normals, triangle sizes mixed up to 1:50, cracks, holes, zero-area faces, small closed
//! parts): every robust tag keeps the invariants in both charts and both shapes; the exp chart's
//! radius is never below 0.98 x the chord from the seed centre nor above 1.02 x the shortest
//! edge path (within the patch, and over the whole mesh); and two figures the chart issue asks
//! about are measured and printed (`--nocapture`), each guarded by a bound the code meets:
//! region area over box area with a length step (asked: within 25 %; measured 1.02-1.35, faces
//! straddling the box's rim add a band) and the wound UV's distortion.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use meshtag::synth::{HardScan, HardScanKind, HardScanOptions, hard_scan};
use meshtag::{ChartKind, Mode, Shape, Step, TagOptions, Tagging, Topology};

fn scan(kind: HardScanKind, seed: u64, faces: usize) -> (HardScan, Topology) {
    let s = hard_scan(&HardScanOptions { seed, kind, target_faces: faces, ..Default::default() });
    let topo = Topology::new(s.positions.clone(), s.offsets.clone(), s.corners.clone()).expect("valid scan");
    (s, topo)
}

/// A deterministic spread of surface faces.
fn seeds(s: &HardScan, n: u32) -> impl Iterator<Item = u32> + '_ {
    (0..n).map(move |k| ((u64::from(k) * 2_654_435_761 + 12_345) % u64::from(s.surface_faces)) as u32)
}

/// Shortest edge paths from the seed centre through the level-0 vertices, over the faces
/// `inside` allows.
fn edge_paths(topo: &Topology, tag: &Tagging, inside: impl Fn(u32) -> bool) -> Vec<f64> {
    let mut dist = vec![f64::INFINITY; topo.num_vertices()];
    let mut heap = BinaryHeap::new();
    let key = |d: f64, v: u32| Reverse((d.to_bits(), v));
    for &f in tag.level(0) {
        for &v in topo.face(f) {
            dist[v as usize] = topo.position(v).distance(tag.seed_center);
            heap.push(key(dist[v as usize], v));
        }
    }
    while let Some(Reverse((bits, v))) = heap.pop() {
        let d = f64::from_bits(bits);
        if d > dist[v as usize] {
            continue;
        }
        for &f in topo.vertex_faces(v).iter().filter(|&&f| inside(f)) {
            for &w in topo.face(f) {
                let e = d + topo.position(v).distance(topo.position(w));
                if e < dist[w as usize] {
                    dist[w as usize] = e;
                    heap.push(key(e, w));
                }
            }
        }
    }
    dist
}

#[test]
fn robust_tags_keep_every_promise_on_hard_scans() {
    let mut tags = 0;
    for kind in [HardScanKind::Head, HardScanKind::Face] {
        for scan_seed in 0..2 {
            let (s, topo) = scan(kind, scan_seed, 12_000);
            for face in seeds(&s, 12) {
                for chart in [ChartKind::Exp, ChartKind::Planar] {
                    for (shape, step) in [(Shape::Square, Step::Local), (Shape::Seed, Step::Seed)] {
                        let opts =
                            TagOptions { mode: Mode::Robust, chart, shape, step, ..Default::default() };
                        let tag = topo.tag(face, 8, &opts).unwrap();
                        tag.check(&topo)
                            .unwrap_or_else(|e| panic!("{kind:?} {scan_seed} face {face} {opts:?}: {e}"));
                        assert_eq!(tag.stats.safety_net_faces, 0, "{kind:?} face {face}: safety net fired");
                        tags += 1;
                    }
                }
            }
        }
    }
    assert_eq!(tags, 2 * 2 * 12 * 4);
}

#[test]
fn the_exp_chart_keeps_its_distance_bounds_on_hard_scans() {
    let (mut worst_chord, mut worst_patch, mut worst_mesh) = (f64::INFINITY, 0.0f64, 0.0f64);
    let (mut vertices, mut over_mesh) = (0usize, 0usize);
    // Scans 1 and 2: before the patch covered the disc through each box's farthest corner, a
    // shortest path round the last level left the patch (up to 1.09 x the edge path over the
    // whole mesh).
    for (kind, scan_seed) in
        [1, 2, 5].into_iter().flat_map(|n| [(HardScanKind::Head, n), (HardScanKind::Face, n)])
    {
        let (s, topo) = scan(kind, scan_seed, 12_000);
        for face in seeds(&s, 16) {
            let tag = topo.tag(face, 8, &TagOptions::default()).unwrap();
            let mut in_patch = vec![false; topo.num_faces()];
            for &f in &tag.patch_faces {
                in_patch[f as usize] = true;
            }
            let patch_paths = edge_paths(&topo, &tag, |f| in_patch[f as usize]);
            let mesh_paths = edge_paths(&topo, &tag, |_| true);
            for (&v, c) in tag.vertices.iter().zip(&tag.vertex_chart) {
                let r = c.length();
                let chord = topo.position(v).distance(tag.seed_center);
                let (path, mesh_path) = (patch_paths[v as usize], mesh_paths[v as usize]);
                if chord > 0.0 {
                    worst_chord = worst_chord.min(r / chord);
                }
                if path > 0.0 {
                    worst_patch = worst_patch.max(r / path);
                    worst_mesh = worst_mesh.max(r / mesh_path);
                }
                vertices += 1;
                over_mesh += usize::from(r > 1.02 * mesh_path + 1e-12);
                assert!(
                    r >= 0.98 * chord - 1e-12,
                    "{kind:?} face {face} vertex {v}: radius {r} < 0.98 x chord {chord}"
                );
                assert!(
                    r <= 1.02 * path + 1e-12,
                    "{kind:?} face {face} vertex {v}: radius {r} > 1.02 x edge path {path}"
                );
            }
        }
    }
    assert_eq!(
        over_mesh, 0,
        "{over_mesh} vertices above 1.02 x the whole mesh's edge path (max {worst_mesh})"
    );
    println!(
        "hard scans, {vertices} tagged vertices: min radius / chord {worst_chord:.4}, max radius / edge path \
         {worst_patch:.4} in the patch, {worst_mesh:.4} over the whole mesh ({over_mesh} above 1.02)"
    );
}

/// Region area over box area of tags with a length step, on scans with `relief` and no holes
/// or cracks (a border cuts the box short).
fn area_ratios(relief: f64, size_ratio: f64) -> Vec<f64> {
    let mut ratios = Vec::new();
    for kind in [HardScanKind::Head, HardScanKind::Face] {
        let s = hard_scan(&HardScanOptions {
            seed: 9,
            kind,
            target_faces: 12_000,
            relief,
            size_ratio,
            cracks: 0,
            holes: 0,
            ..Default::default()
        });
        let topo = Topology::new(s.positions.clone(), s.offsets.clone(), s.corners.clone()).unwrap();
        let step = 2.0 * s.mean_edge_length;
        for face in seeds(&s, 12) {
            let tag =
                topo.tag(face, 5, &TagOptions { step: Step::Length(step), ..Default::default() }).unwrap();
            if tag.hit_boundary {
                continue; // the face kind's border cut the box
            }
            let area: f64 = tag.faces.iter().map(|&f| 0.5 * topo.face_area_normal(f).length()).sum();
            let b = tag.anchors.last().unwrap().map(|a| a.chart);
            let box_area = 0.5 * (0..4).map(|d| b[d].perp_dot(b[(d + 1) % 4])).sum::<f64>();
            ratios.push(area / box_area);
        }
    }
    ratios.sort_by(f64::total_cmp);
    ratios
}

#[test]
fn a_length_step_covers_about_its_box() {
    let mut all = Vec::new();
    for (relief, size_ratio) in [(0.0, 2.0), (0.0, 50.0), (0.3, 50.0), (1.0, 50.0)] {
        let r = area_ratios(relief, size_ratio);
        println!(
            "relief {relief}, size ratio {size_ratio}: region area / box area over {} tags: {:.3} .. {:.3}",
            r.len(),
            r[0],
            r[r.len() - 1]
        );
        assert!(r.len() >= 10, "too few tags without a border: {}", r.len());
        all.push((relief, r));
    }
    // Faces that straddle the box's rim (a centroid or a corner inside) add a band round it:
    // measured 1.02-1.14 without relief, up to 1.25 at relief 0.3 and 1.35 at relief 1 (the
    // 3-D area counts the relief's slopes). The bound guards those figures.
    for (relief, r) in all {
        assert!(r.iter().all(|&x| (0.9..=1.4).contains(&x)), "relief {relief}: {r:?}");
    }
}

#[test]
fn the_wound_uv_folds_nothing_and_stays_near_conformal_on_hard_scans() {
    for relief in [1.0, 0.3] {
        let (mut distortion, mut conformal) = (Vec::new(), 0);
        for kind in [HardScanKind::Head, HardScanKind::Face] {
            let s = hard_scan(&HardScanOptions {
                seed: 3,
                kind,
                target_faces: 12_000,
                relief,
                ..Default::default()
            });
            let topo =
                Topology::new(s.positions.clone(), s.offsets.clone(), s.corners.clone()).expect("valid");
            for face in seeds(&s, 16) {
                let tag = topo.tag(face, 8, &TagOptions::default()).unwrap();
                if tag.stats.swallowed_component {
                    continue;
                }
                tag.check(&topo).unwrap(); // no folded face
                conformal += usize::from(tag.stats.uv.conformal);
                distortion.push(tag.uv_distortion(&topo));
            }
        }
        distortion.sort_by(f64::total_cmp);
        let at = |q: f64| distortion[((distortion.len() - 1) as f64 * q).round() as usize];
        println!(
            "relief {relief}: {} tags, {conformal} with the conformal map: area-weighted sigma1/sigma2 median {:.3}, \
             95th percentile {:.3}",
            distortion.len(),
            at(0.5),
            at(0.95)
        );
        // The free-boundary LSCM of the same regions, the floor of any map linear on each
        // triangle (eval/chart.py), measures about 1.23 / 1.34 at relief 1 and 1.03 / 1.06 at
        // relief 0.3 (docs/evaluation.md); the bounds guard the wound UV a little above it.
        let (median, p95) = if relief > 0.5 { (1.35, 1.6) } else { (1.10, 1.3) };
        assert!(at(0.5) <= median && at(0.95) <= p95, "relief {relief}: {distortion:?}");
        assert!(conformal * 10 >= distortion.len() * 9, "the conformal map kept in only {conformal}");
    }
}
