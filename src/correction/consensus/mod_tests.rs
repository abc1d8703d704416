//! Unit tests of [`super`]'s own functions: the coarse pass's radius and the shift applied. The
//! concepts' tests are beside their files (`anchors_tests.rs`, `passes_tests.rs`,
//! `local_grids_tests.rs`, `checks_tests.rs`).

use super::*;

fn shift_field(dx: f64, dy: f64) -> PhotoField {
    let mut f = PhotoField::zero(640, 480);
    f.params[0] = dx;
    f.params[3] = dy;
    f
}

fn obs(u: f32, v: f32) -> super::super::Observation {
    super::super::Observation { photo: 0, weight: 1.0, pixel: [u, v], edge_px: super::super::Observation::FAR }
}

#[test]
fn the_applied_shift_is_field_plus_grid_and_never_beyond_the_limit() {
    let local = LocalField { origin: [0.0, 0.0], spacing: 100.0, nx: 8, ny: 6, values: vec![[1.0, -2.0]; 48] };
    let d = applied_shift(&shift_field(3.0, 4.0), &local, &obs(200.0, 150.0), 12.0);
    assert!((d[0] - 4.0).abs() < 1e-12 && (d[1] - 2.0).abs() < 1e-12, "{d:?}");
    // 30 px by 40 px asked, 10 px allowed: 6 by 8, the direction kept.
    let d = applied_shift(&shift_field(30.0, 40.0), &LocalField::zero(), &obs(200.0, 150.0), 10.0);
    assert!((d[0] - 6.0).abs() < 1e-12 && (d[1] - 8.0).abs() < 1e-12, "{d:?}");
    let zero = applied_shift(&PhotoField::zero(640, 480), &LocalField::zero(), &obs(10.0, 10.0), 10.0);
    assert_eq!(zero, [0.0, 0.0]);
}

#[test]
fn the_top_radius_covers_the_search_and_the_widened_limit_doubles_it() {
    let params = CorrectionParams { mode: super::super::CorrectionMode::Consensus, ..Default::default() };
    for diag in [800.0, 1000.0, 2500.0, 6576.0] {
        let s = params.sizes(diag);
        assert!(s.search_px >= 0.02 * diag - 1e-9 && s.search_px >= 12.0, "{s:?}");
        let reach = (top_radius(s) << s.top_level) as f64;
        assert!(reach >= s.search_px, "diag {diag}: reach {reach} for {s:?}");
        assert!(top_radius(s) <= CorrectionParams::TOP_RADIUS || s.top_level == MAX_LEVEL, "{s:?}");
        assert_eq!(s.widened_px, 2.0 * s.search_px);
    }
    // An explicit search is kept as given.
    let explicit = CorrectionParams { search_px: 9.0, ..params }.sizes(800.0);
    assert_eq!((explicit.search_px, explicit.widened_px), (9.0, 0.0));
}
