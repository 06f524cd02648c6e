//! Wall time of the `tag8` workload, for comparing two builds in one run (the machine's speed
//! moves too much between runs): `target/release/examples/tagtime [cells] [levels] [rounds]
//! [repeats]` times each of 64 seeds near the middle of a shuffled jittered grid of `cells`²
//! cells (224: 100k faces, 708: 1M faces) `repeats` times in a row (default 4; 1 leaves the
//! caches as cold as `cargo bench` does) and prints the median of each round, in ms.
//! Build the other commit in a worktree and alternate the two binaries.
#[path = "../tests/common/mod.rs"]
mod common;
use std::time::Instant;

use meshtag::TagOptions;

fn main() {
    let arg =
        |i: usize, default: usize| std::env::args().nth(i).map_or(default, |s| s.parse().expect("a count"));
    let (cells, levels, rounds, repeats) = (arg(1, 224), arg(2, 8) as u32, arg(3, 5), arg(4, 4));
    let mesh = common::shuffled_bench_grid(cells);
    let topo = mesh.topology();
    let seeds = common::middle_seeds(&mesh, &topo, 64);
    let opts = TagOptions::default();
    let medians: Vec<String> = (0..rounds)
        .map(|_| {
            let mut ms: Vec<f64> = Vec::new();
            for &seed in &seeds {
                for _ in 0..repeats {
                    let start = Instant::now();
                    std::hint::black_box(topo.tag(seed, levels, &opts).expect("tag"));
                    ms.push(start.elapsed().as_secs_f64() * 1e3);
                }
            }
            ms.sort_by(f64::total_cmp);
            format!("{:.3}", ms[ms.len() / 2])
        })
        .collect();
    println!("{cells}x{cells} cells, {levels} levels: {}", medians.join(" "));
}
