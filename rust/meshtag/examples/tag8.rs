//! A fixed workload for instruction counting (deterministic, unlike wall time on a shared
//! machine): `valgrind --tool=callgrind target/release/examples/tag8 [levels]`. The mesh and
//! seeds are those of `benches/tag.rs` at 100k faces: a jittered grid with shuffled faces,
//! 64 seeds near the middle, default options.
#[path = "../tests/common/mod.rs"]
mod common;
use meshtag::TagOptions;
fn main() {
    let levels: u32 = std::env::args().nth(1).map(|s| s.parse().expect("levels")).unwrap_or(8);
    let mesh = common::shuffled_bench_grid(224);
    let topo = mesh.topology();
    let seeds = common::middle_seeds(&mesh, &topo, 64);
    let mut faces = 0;
    for &seed in &seeds {
        faces += topo.tag(seed, levels, &TagOptions::default()).expect("tag").faces.len();
    }
    println!(
        "{} tags of {levels} levels: {:.0} faces per tag",
        seeds.len(),
        faces as f64 / seeds.len() as f64
    );
}
