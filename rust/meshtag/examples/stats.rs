#[path = "../tests/common/mod.rs"]
mod common;
use meshtag::*;
use std::time::Instant;
fn main() {
    let mut rng = common::Rng(42);
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(224);
    let m = common::jittered_grid(n, 0.6, &mut rng, |_, _| 0.0);
    let t0 = Instant::now();
    let topo = m.topology();
    println!("topology {:?}", t0.elapsed());
    let seed = common::grid_face(n, n / 2, n / 2);
    for levels in [8u32, 16, 32] {
        let mut times = vec![];
        let mut tag = None;
        for _ in 0..20 {
            let t = Instant::now();
            tag = Some(topo.tag(seed, levels, &TagOptions::default()).unwrap());
            times.push(t.elapsed());
        }
        times.sort();
        let tag = tag.unwrap();
        println!("levels {levels}: median {:?} faces {} stats {:?}", times[10], tag.faces.len(), tag.stats);
    }
}
