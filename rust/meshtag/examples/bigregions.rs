//! Large regions on the hard head: `cargo run --release -p meshtag --example bigregions [LEVELS] [SEEDS]`.
//!
//! Tags LEVELS levels (default 64: regions of 40k-110k faces) from the first SEEDS (default 6)
//! seed faces of `scantime` on the 124k-face hard head of seed 4, default options, and prints
//! per tag the region's faces, the time, the area-weighted sigma1 / sigma2 of the wound UV and
//! how it was repaired (`stats.uv`: `global` = the whole region re-embedded).

use std::time::Instant;

use meshtag::synth::{HardScanKind, HardScanOptions, hard_scan};
use meshtag::{TagOptions, Topology};

fn main() {
    let mut args = std::env::args().skip(1);
    let levels: u32 = args.next().map_or(64, |a| a.parse().expect("LEVELS"));
    let seeds: u64 = args.next().map_or(6, |a| a.parse().expect("SEEDS"));
    let s = hard_scan(&HardScanOptions {
        seed: 4,
        kind: HardScanKind::Head,
        target_faces: 124_000,
        ..Default::default()
    });
    let topo = Topology::new(s.positions.clone(), s.offsets.clone(), s.corners.clone()).expect("valid");
    for k in 0..seeds {
        let face = ((k * 2_654_435_761 + 99) % u64::from(s.surface_faces)) as u32;
        let t = Instant::now();
        let tag = topo.tag(face, levels, &TagOptions::default()).expect("tag");
        let ms = t.elapsed().as_secs_f64() * 1e3;
        println!(
            "face {face}: {} faces, {ms:.0} ms, sigma1/sigma2 {:.3}, {:?}",
            tag.faces.len(),
            tag.uv_distortion(&topo),
            tag.stats.uv
        );
    }
}
