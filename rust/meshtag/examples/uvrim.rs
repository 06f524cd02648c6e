//! How well the wound UV fills the unit square, beside its distortion:
//! `cargo run --release -p meshtag --example uvrim -- MESH...`.
//!
//! MESH names optional test meshes (`MESHTAG_MESHES`). Over 30 spread seed faces at level 8
//! (default options; tags that reach a border are skipped) it prints the median and 95th
//! percentile of the area-weighted sigma1 / sigma2 (`Tagging::uv_distortion`), the median of
//! how far the UV reaches outside the unit square (the largest overshoot of any vertex past a
//! side), and the median and largest distance from a corner of the square to the vertex
//! nearest it (the worst of the four corners per tag).
#[path = "../tests/common/mod.rs"]
mod common;
use meshtag::TagOptions;
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    for name in &args {
        let m = common::TEST_MESHES.iter().find(|m| m.name == name.as_str()).unwrap().load().unwrap();
        let t = m.topology();
        let mut sig = Vec::new();
        let mut dev = Vec::new();
        let mut corner = Vec::new();
        for k in 0..30u32 {
            let f = (k * 7919 + 13) % t.num_faces() as u32;
            let tag = t.tag(f, 8, &TagOptions::default()).unwrap();
            if tag.hit_boundary {
                continue;
            }
            sig.push(tag.uv_distortion(&t));
            // distance of each vertex outside / on the rim from the square's boundary: max over all vertices of dist to boundary for those outside, and the UV extent
            let (mut lo, mut hi) = ([f32::MAX; 2], [f32::MIN; 2]);
            for uv in &tag.vertex_uv {
                for a in 0..2 {
                    lo[a] = lo[a].min(uv[a]);
                    hi[a] = hi[a].max(uv[a]);
                }
            }
            dev.push(((-lo[0]).max(-lo[1]).max(hi[0] - 1.0).max(hi[1] - 1.0)) as f64);
            // nearest vertex to each corner
            let mut worst = 0.0f64;
            for c in [[0.0f32, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]] {
                let d = tag
                    .vertex_uv
                    .iter()
                    .map(|p| ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt())
                    .fold(f32::MAX, f32::min);
                worst = worst.max(d as f64);
            }
            corner.push(worst);
        }
        let med = |mut v: Vec<f64>, q: f64| {
            v.sort_by(f64::total_cmp);
            v[((v.len() - 1) as f64 * q).round() as usize]
        };
        println!(
            "{name}: {} tags sigma median {:.3} p95 {:.3}; outside square max median {:.3}; corner gap median {:.3} max {:.3}",
            sig.len(),
            med(sig.clone(), 0.5),
            med(sig, 0.95),
            med(dev, 0.5),
            med(corner.clone(), 0.5),
            med(corner, 1.0)
        );
    }
}
