//! One workload for instruction counting: `valgrind --tool=callgrind target/release/examples/tag8`.
#[path = "../tests/common/mod.rs"]
mod common;
use meshtag::*;
fn main() {
    let mut rng = common::Rng(42);
    let levels: u32 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(8);
    let n = 224;
    let m = common::jittered_grid(n, 0.6, &mut rng, |_, _| 0.0);
    let topo = m.topology();
    let mut faces = 0;
    for k in 0..20 {
        let seed = common::grid_face(n, n / 2 + k % 5, n / 2 + k / 5);
        faces += topo.tag(seed, levels, &TagOptions::default()).unwrap().faces.len();
    }
    println!("{faces}");
}
