//! Benchmarks of the core (not part of the test suite): `cargo bench -p meshtag`.
//!
//! - topology of a 1M-triangle mesh (jittered 708 x 708 grid, face order shuffled, and in grid
//!   order), beside a plain serial counting sort of the same vertex -> face CSR (shuffled);
//! - a tag of 8, 16 and 32 levels on a 100k-face and a 1M-face irregular mesh, default options,
//!   seeds near the middle: the cost must follow the region, not the mesh.

#[path = "../tests/common/mod.rs"]
mod common;

use std::sync::LazyLock;

use common::Mesh;
use divan::Bencher;
use meshtag::{TagOptions, Topology};

fn main() {
    divan::main();
}

fn mesh(cells: usize) -> Mesh {
    common::shuffled_bench_grid(cells)
}

static M1: LazyLock<Mesh> = LazyLock::new(|| mesh(708));
/// The same grid with its faces in grid order (face order following vertex order).
static M1_GRID: LazyLock<Mesh> = LazyLock::new(|| common::bench_grid(708, &mut common::Rng(42)));
static T100K: LazyLock<(Topology, Vec<u32>)> = LazyLock::new(|| with_seeds(mesh(224)));
static T1M: LazyLock<(Topology, Vec<u32>)> = LazyLock::new(|| with_seeds(M1.clone()));

/// The topology and 64 seed faces near the middle of the mesh.
fn with_seeds(m: Mesh) -> (Topology, Vec<u32>) {
    let topo = m.topology();
    let seeds = common::middle_seeds(&m, &topo, 64);
    (topo, seeds)
}

#[divan::bench(sample_count = 15)]
fn topology_1m_triangles(b: Bencher) {
    let m = &*M1;
    b.with_inputs(|| (m.positions.clone(), m.offsets.clone(), m.corners.clone()))
        .bench_values(|(p, o, c)| Topology::new(p, o, c).unwrap());
}

#[divan::bench(sample_count = 15)]
fn topology_1m_triangles_grid_order(b: Bencher) {
    let m = &*M1_GRID;
    b.with_inputs(|| (m.positions.clone(), m.offsets.clone(), m.corners.clone()))
        .bench_values(|(p, o, c)| Topology::new(p, o, c).unwrap());
}

/// Baseline: the same vertex -> face CSR by a serial counting sort, no validation.
#[divan::bench(sample_count = 15)]
fn csr_serial_counting_sort_1m(b: Bencher) {
    let m = &*M1;
    b.bench(|| common::serial_counting_sort(m));
}

fn bench_tag(b: Bencher, t: &(Topology, Vec<u32>), levels: u32) {
    let (topo, seeds) = t;
    let mut k = 0;
    b.bench_local(|| {
        k = (k + 1) % seeds.len();
        topo.tag(seeds[k], levels, &TagOptions::default()).unwrap()
    });
}

#[divan::bench(args = [8, 16, 32], sample_count = 64, sample_size = 1)]
fn tag_100k_faces(b: Bencher, levels: u32) {
    bench_tag(b, &T100K, levels);
}

#[divan::bench(args = [8, 16, 32], sample_count = 64, sample_size = 1)]
fn tag_1m_faces(b: Bencher, levels: u32) {
    bench_tag(b, &T1M, levels);
}
