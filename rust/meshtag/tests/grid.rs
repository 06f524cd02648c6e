//! Shapes whose answers are known: the paper's count on a regular grid (Section 3.3.4).

mod common;

use common::{grid_face, regular_grid};
use meshtag::{ChartKind, Mode, Shape, TagOptions};

#[test]
fn regular_grid_level_i_holds_16i_triangles_in_both_modes_and_charts() {
    let n = 41;
    let topo = regular_grid(n).topology();
    let seed = grid_face(n, 20, 20);
    for mode in [Mode::Robust, Mode::Faithful] {
        for chart in [ChartKind::Exp, ChartKind::Planar] {
            let opts = TagOptions { mode, chart, shape: Shape::Seed, ..Default::default() };
            let tag = topo.tag(seed, 8, &opts).unwrap();
            let counts: Vec<usize> = (0..=tag.levels_reached).map(|l| tag.level(l).len()).collect();
            let expected: Vec<usize> = (0..=8).map(|i| if i == 0 { 2 } else { 16 * i }).collect();
            assert_eq!(counts, expected, "{mode:?} {chart:?}");
            assert!(!tag.hit_boundary);
            tag.check(&topo).unwrap_or_else(|e| panic!("{mode:?} {chart:?}: {e}"));
            assert_eq!(tag.stats.safety_net_faces, 0);
        }
    }
}
