//! Wall time of the topology build, for comparing two builds in one run (the machine's speed
//! moves too much between runs): `target/release/examples/buildtime [cells] [order] [rounds]`
//! builds `Topology::from_triangles` on a jittered grid of `cells`² cells (708: 1M triangles),
//! faces in `grid` order or `shuffled` (default), 9 times per round, beside a plain serial
//! counting sort of the same vertex -> face CSR, and prints each round's medians in ms.
//! Build the other commit in a worktree and alternate the two binaries.
#[path = "../tests/common/mod.rs"]
mod common;
use std::time::Instant;

fn median(mut ms: Vec<f64>) -> f64 {
    ms.sort_by(f64::total_cmp);
    ms[ms.len() / 2]
}

fn main() {
    let cells = std::env::args().nth(1).map_or(708, |s| s.parse().expect("a cell count"));
    let order = std::env::args().nth(2).unwrap_or_else(|| "shuffled".into());
    let rounds = std::env::args().nth(3).map_or(3, |s| s.parse().expect("a round count"));
    let mesh = match order.as_str() {
        "grid" => common::bench_grid(cells, &mut common::Rng(42)),
        "shuffled" => common::shuffled_bench_grid(cells),
        _ => panic!("order: grid or shuffled"),
    };
    let triangles: Vec<[u32; 3]> = mesh.corners.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    for _ in 0..rounds {
        let (mut core, mut serial) = (Vec::new(), Vec::new());
        for _ in 0..9 {
            let positions = mesh.positions.clone();
            let start = Instant::now();
            let topo = meshtag::Topology::from_triangles(positions, &triangles).expect("a valid mesh");
            core.push(start.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(&topo);
            drop(topo);
            let start = Instant::now();
            let csr = std::hint::black_box(common::serial_counting_sort(&mesh));
            serial.push(start.elapsed().as_secs_f64() * 1e3);
            drop(csr);
        }
        println!(
            "{cells}x{cells} cells, {order}: from_triangles {:.1} ms, serial counting sort {:.1} ms",
            median(core),
            median(serial)
        );
    }
}
