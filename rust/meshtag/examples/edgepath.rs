//! The chart's radius against the edge-path (Dijkstra) distance from the seed centre:
//! `cargo run --release -p meshtag --example edgepath -- MESH [SEED FACES... | spread N]`.
//!
//! MESH is `hard N` / `hardface N` (a 12k-face hard scan of seed N, 10 spread seed faces) or the
//! name of an optional test mesh (`MESHTAG_MESHES`; 10 spread seed faces unless given, or N
//! with `spread N`). The paths start at the seed centre, joined to level 0's corners. Per
//! level-8 tag (default options) it prints the largest chart radius / edge-path distance over
//! the region's vertices, and how many exceed 1.02, with the paths through the whole mesh and
//! through the tag's patch only (a geodesic is never longer than an edge path; where the first
//! exceeds 1 and the second does not, the shorter path leaves the patch).
#[path = "../tests/common/mod.rs"]
mod common;
use meshtag::synth::{HardScanKind, HardScanOptions, hard_scan};
use meshtag::{TagOptions, Topology};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

fn dijkstra(topo: &Topology, sources: &[(u32, f64)], allowed_face: &dyn Fn(u32) -> bool) -> Vec<f64> {
    let n = topo.num_vertices();
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); n];
    for f in 0..topo.num_faces() as u32 {
        if !allowed_face(f) {
            continue;
        }
        let vs = topo.face(f);
        for j in 0..vs.len() {
            let (a, b) = (vs[j], vs[(j + 1) % vs.len()]);
            adj[a as usize].push(b);
            adj[b as usize].push(a);
        }
    }
    let mut d = vec![f64::INFINITY; n];
    let mut h = BinaryHeap::new();
    for &(v, x) in sources {
        d[v as usize] = x;
        h.push(Reverse(((x * 1e12) as u64, v)));
    }
    while let Some(Reverse((_, v))) = h.pop() {
        let dv = d[v as usize];
        for &w in &adj[v as usize] {
            let nd = dv + topo.position(v).distance(topo.position(w));
            if nd < d[w as usize] {
                d[w as usize] = nd;
                h.push(Reverse(((nd * 1e12) as u64, w)));
            }
        }
    }
    d
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (topo, seeds): (Topology, Vec<u32>) = if args[0] == "hard" || args[0] == "hardface" {
        let kind = if args[0] == "hard" { HardScanKind::Head } else { HardScanKind::Face };
        let s = hard_scan(&HardScanOptions {
            seed: args[1].parse().unwrap(),
            kind,
            target_faces: 12_000,
            ..Default::default()
        });
        (
            Topology::new(s.positions, s.offsets, s.corners).unwrap(),
            (0..10).map(|k| (k * 977 + 13) % s.surface_faces).collect(),
        )
    } else {
        let m = common::TEST_MESHES.iter().find(|m| m.name == args[0]).unwrap().load().unwrap();
        let t = m.topology();
        let spread = |n: u32| (0..n).map(|k| (k * 7919 + 13) % t.num_faces() as u32).collect();
        let seeds = match args.get(1).map(String::as_str) {
            None => spread(10),
            Some("spread") => spread(args[2].parse().unwrap()),
            Some(_) => args[1..].iter().map(|a| a.parse().unwrap()).collect(),
        };
        (t, seeds)
    };
    let (mut tags_over, mut worst) = (0, (0.0f64, 0u32));
    for seed in seeds {
        let tag = topo.tag(seed, 8, &TagOptions::default()).unwrap();
        let mut level0: Vec<u32> = tag.level(0).iter().flat_map(|&f| topo.face(f).to_vec()).collect();
        level0.sort_unstable();
        level0.dedup();
        let src: Vec<(u32, f64)> =
            level0.iter().map(|&v| (v, topo.position(v).distance(tag.seed_center))).collect();
        let whole = dijkstra(&topo, &src, &|_| true);
        let inpatch: std::collections::HashSet<u32> = tag.patch_faces.iter().copied().collect();
        let patch = dijkstra(&topo, &src, &|f| inpatch.contains(&f));
        let (mut worst_w, mut worst_p, mut over_w, mut over_p) = (0.0f64, 0.0f64, 0, 0);
        for (k, &v) in tag.vertices.iter().enumerate() {
            let r = tag.vertex_chart[k].length();
            let (a, b) = (r / whole[v as usize], r / patch[v as usize]);
            worst_w = worst_w.max(a);
            worst_p = worst_p.max(b);
            over_w += usize::from(a > 1.02);
            over_p += usize::from(b > 1.02);
        }
        println!(
            "seed {seed}: {} verts, radius/whole-mesh path max {worst_w:.3} ({over_w} > 1.02), radius/patch path max {worst_p:.3} ({over_p} > 1.02)",
            tag.vertices.len()
        );
        tags_over += usize::from(over_w > 0);
        if worst_w > worst.0 {
            worst = (worst_w, seed);
        }
    }
    println!(
        "tags with a vertex above 1.02 over the whole mesh: {tags_over}; largest {:.3} (seed {})",
        worst.0, worst.1
    );
}
