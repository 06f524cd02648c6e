//! A fixed workload for instruction counting (deterministic, unlike wall time on a shared
//! machine): `valgrind --tool=callgrind target/release/examples/tag8 [levels]`. The mesh and
//! seeds are those of `benches/tag.rs` at 100k faces: a jittered grid with shuffled faces,
//! 64 seeds near the middle, default options.
#[path = "../tests/common/mod.rs"]
mod common;
use meshtag::{TagOptions, Topology};
fn main() {
    let levels: u32 = std::env::args().nth(1).map(|s| s.parse().expect("levels")).unwrap_or(8);
    let (topo, seeds) = with_seeds(shuffled(224));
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

fn shuffled(cells: usize) -> common::Mesh {
    let mut rng = common::Rng(42);
    let grid = common::jittered_grid(cells, 0.6, &mut rng, |x, y| 0.05 * (x * 0.01).sin() * y);
    let mut order: Vec<usize> = (0..grid.num_faces()).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, rng.below(i + 1));
    }
    let mut out = common::Mesh { positions: grid.positions.clone(), ..common::Mesh::new() };
    for f in order {
        out.push_face(grid.face(f));
    }
    out
}

fn with_seeds(m: common::Mesh) -> (Topology, Vec<u32>) {
    let topo = m.topology();
    let (lo, hi) =
        m.positions.iter().fold((glam::DVec3::splat(f64::MAX), glam::DVec3::splat(f64::MIN)), |(a, b), p| {
            (a.min(*p), b.max(*p))
        });
    let mid = (lo + hi) / 2.0;
    let span = (hi - lo).length() / 20.0;
    let seeds = (0..topo.num_faces() as u32)
        .filter(|&f| (topo.face_centroid(f) - mid).length() < span)
        .take(64)
        .collect();
    (topo, seeds)
}
