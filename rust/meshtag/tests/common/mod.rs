//! Mesh generators and loaders shared by the integration tests and benchmarks.
#![allow(dead_code)]

use std::path::PathBuf;

use glam::DVec3;
use meshtag::Topology;

/// A small deterministic PRNG (SplitMix64), so generated meshes need no extra crate.
pub struct Rng(pub u64);
impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// A polygon mesh as flat arrays.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub positions: Vec<DVec3>,
    pub offsets: Vec<u32>,
    pub corners: Vec<u32>,
}

impl Mesh {
    pub fn new() -> Mesh {
        Mesh {
            positions: Vec::new(),
            offsets: vec![0],
            corners: Vec::new(),
        }
    }
    pub fn push_face(&mut self, vs: &[u32]) {
        self.corners.extend_from_slice(vs);
        self.offsets.push(self.corners.len() as u32);
    }
    pub fn num_faces(&self) -> usize {
        self.offsets.len() - 1
    }
    pub fn topology(&self) -> Topology {
        Topology::new(
            self.positions.clone(),
            self.offsets.clone(),
            self.corners.clone(),
        )
        .expect("valid mesh")
    }
    /// Appends another mesh as a separate component.
    pub fn append(&mut self, other: &Mesh) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        for f in 0..other.num_faces() {
            let vs: Vec<u32> = other.corners
                [other.offsets[f] as usize..other.offsets[f + 1] as usize]
                .iter()
                .map(|v| v + base)
                .collect();
            self.push_face(&vs);
        }
    }
    pub fn face(&self, f: usize) -> &[u32] {
        &self.corners[self.offsets[f] as usize..self.offsets[f + 1] as usize]
    }
}

/// `n x n` unit cells, two triangles each, diagonal from (i,j) to (i+1,j+1) unless `diag` says
/// otherwise per cell; `height` lifts vertices.
pub fn grid_with(
    n: usize,
    mut diag: impl FnMut(usize, usize) -> bool,
    mut pos: impl FnMut(usize, usize) -> DVec3,
) -> Mesh {
    let mut m = Mesh::new();
    for j in 0..=n {
        for i in 0..=n {
            m.positions.push(pos(i, j));
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if diag(i, j) {
                m.push_face(&[a, b, c]);
                m.push_face(&[a, c, d]);
            } else {
                m.push_face(&[a, b, d]);
                m.push_face(&[b, c, d]);
            }
        }
    }
    m
}

/// The regular grid of the paper's count: one diagonal direction in every cell.
pub fn regular_grid(n: usize) -> Mesh {
    grid_with(n, |_, _| true, |i, j| DVec3::new(i as f64, j as f64, 0.0))
}

/// The triangle of the cell `(i, j)` of a regular grid (first of its two).
pub fn grid_face(n: usize, i: usize, j: usize) -> u32 {
    (2 * (j * n + i)) as u32
}

/// Quad grid.
pub fn quad_grid(n: usize, mut pos: impl FnMut(usize, usize) -> DVec3) -> Mesh {
    let mut m = Mesh::new();
    for j in 0..=n {
        for i in 0..=n {
            m.positions.push(pos(i, j));
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    for j in 0..n {
        for i in 0..n {
            m.push_face(&[id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    m
}

/// Path of a mesh in the shared folder, `../shared/meshes/NAME` from the project root.
pub fn shared_mesh_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/meshes")
        .join(name)
}

/// Reads the `v` and `f` lines of an OBJ file (faces may be `a/b/c`; 1-based or negative).
pub fn load_obj(name: &str) -> Mesh {
    let path = shared_mesh_path(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut m = Mesh::new();
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f64> = it.take(3).map(|x| x.parse().expect("number")).collect();
                m.positions.push(DVec3::new(c[0], c[1], c[2]));
            }
            Some("f") => {
                let n = m.positions.len() as i64;
                let vs: Vec<u32> = it
                    .map(|tok| {
                        let i: i64 = tok
                            .split('/')
                            .next()
                            .expect("index")
                            .parse()
                            .expect("integer");
                        (if i < 0 { n + i } else { i - 1 }) as u32
                    })
                    .collect();
                m.push_face(&vs);
            }
            _ => {}
        }
    }
    m
}
