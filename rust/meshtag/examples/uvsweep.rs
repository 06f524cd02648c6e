//! The wound UV over many tags of generated hard scans:
//! `cargo run --release -p meshtag --example uvsweep [SEEDS]`.
//!
//! Four 30k-face hard scans (heads of seeds 1, 2 and 4, the face of seed 3), SEEDS spread seed
//! faces each (default 30), levels 4, 8 and 12, default options. Prints every tag whose
//! area-weighted sigma1 / sigma2 (`Tagging::uv_distortion`) is above 1.5, then over all tags:
//! how many were re-embedded whole (`stats.uv.global`, `.circle`), how many fail `check`, and
//! the median, 95th percentile and largest sigma1 / sigma2.

use meshtag::synth::{HardScanKind, HardScanOptions, hard_scan};
use meshtag::{TagOptions, Topology};

fn main() {
    let seeds: u64 = std::env::args().nth(1).map_or(30, |a| a.parse().expect("SEEDS"));
    let mut sigmas = Vec::new();
    let (mut global, mut circle, mut failed) = (0, 0, 0);
    for (kind, seed) in
        [(HardScanKind::Head, 1), (HardScanKind::Head, 2), (HardScanKind::Face, 3), (HardScanKind::Head, 4)]
    {
        let s = hard_scan(&HardScanOptions { seed, kind, target_faces: 30_000, ..Default::default() });
        let topo = Topology::new(s.positions.clone(), s.offsets.clone(), s.corners.clone()).expect("valid");
        for k in 0..seeds {
            let face = ((k * 2_654_435_761 + 99) % u64::from(s.surface_faces)) as u32;
            for level in [4, 8, 12] {
                let tag = topo.tag(face, level, &TagOptions::default()).expect("tag");
                failed += usize::from(tag.check(&topo).is_err());
                global += usize::from(tag.stats.uv.global);
                circle += usize::from(tag.stats.uv.circle);
                let sigma = tag.uv_distortion(&topo);
                if sigma > 1.5 {
                    println!(
                        "{kind:?} {seed} face {face} level {level}: sigma1/sigma2 {sigma:.2}, {:?}",
                        tag.stats.uv
                    );
                }
                sigmas.push(sigma);
            }
        }
    }
    sigmas.sort_by(f64::total_cmp);
    let at = |q: f64| sigmas[((sigmas.len() - 1) as f64 * q).round() as usize];
    println!(
        "{} tags: {global} re-embedded whole ({circle} on a circle), {failed} failing check; \
         sigma1/sigma2 median {:.4}, 95th percentile {:.4}, largest {:.2}",
        sigmas.len(),
        at(0.5),
        at(0.95),
        at(1.0)
    );
}
