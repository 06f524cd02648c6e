#[path = "../tests/common/mod.rs"]
mod common;
use meshtag::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let mesh = common::load_obj(&a[1]);
    let topo = mesh.topology();
    let face: u32 = a[2].parse().unwrap();
    let levels: u32 = a[3].parse().unwrap();
    let chart = if a[4] == "exp" { ChartKind::Exp } else { ChartKind::Planar };
    let shape = if a[5] == "square" { Shape::Square } else { Shape::Seed };
    let lv: u32 = a[6].parse().unwrap();
    let tag = topo.tag(face, levels, &TagOptions { chart, shape, ..Default::default() }).unwrap();
    println!("{:?} reached {} hb {}", tag.check(&topo), tag.levels_reached, tag.hit_boundary);
    for l in [lv - 1, lv] {
        let b = tag.anchors[l as usize];
        println!("box {l}: {:?}", b.iter().map(|a| (a.chart.x as f32, a.chart.y as f32)).collect::<Vec<_>>());
    }
    for &f in tag.level(lv) {
        let c = tag.chart_centroid(&topo, f);
        println!("f {f:6} c ({:8.4},{:8.4}) ang {:7.1}", c.x, c.y, c.y.atan2(c.x).to_degrees());
        if a.len() > 7 && a[7] == f.to_string() {
            for v in topo.face(f) {
                let i = tag.vertices.binary_search(v).unwrap();
                println!("   v {v} {:?}", tag.vertex_chart[i]);
            }
        }
    }
}
#[allow(dead_code)]
fn unused() {}
