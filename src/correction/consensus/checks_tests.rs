//! The held-out checks: capped residuals and each photo's verdict.

use super::*;
use crate::correction::SilhouetteSample;
use crate::synthetic::Rng;

/// Held-out pair equations between photos whose true fields are `truth`, at seeded pixels.
fn held_out_pairs(truth: &[PhotoField], rng: &mut Rng, count: usize) -> Vec<FieldEquation> {
    let n = truth.len();
    let mut eqs = Vec::new();
    for i in 0..count {
        let (a, b) = (i % n, (i + 1 + i / n) % n);
        if a == b {
            continue;
        }
        let ua = [rng.range(40.0, 600.0), rng.range(40.0, 440.0)];
        let ub = [rng.range(40.0, 600.0), rng.range(40.0, 440.0)];
        let map = [[1.0 + rng.range(-0.2, 0.2), rng.range(-0.1, 0.1)], [rng.range(-0.1, 0.1), 1.0]];
        let (ea, eb) = (truth[a].eval(ua), truth[b].eval(ub));
        let t = [ea[0] - map[0][0] * eb[0] - map[0][1] * eb[1], ea[1] - map[1][0] * eb[0] - map[1][1] * eb[1]];
        eqs.extend(FieldEquation::pair(a as u32, &truth[a].basis(ua), b as u32, &truth[b].basis(ub), map, t));
    }
    eqs
}

fn shift_field(dx: f64, dy: f64) -> PhotoField {
    let mut f = PhotoField::zero(640, 480);
    f.params[0] = dx;
    f.params[3] = dy;
    f
}

#[test]
fn the_check_keeps_true_fields_and_rejects_a_wrong_one_and_zero_ones() {
    let mut rng = Rng::new(7);
    let truth: Vec<PhotoField> = (0..4)
        .map(|_| {
            let mut f = PhotoField::zero(640, 480);
            let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
            f.params[0] = sign * rng.range(3.0, 8.0);
            f.params[3] = rng.range(-8.0, 8.0);
            f.params[1] = rng.range(-2.0, 2.0);
            f
        })
        .collect();
    let checks = held_out_pairs(&truth, &mut rng, 400);
    // Photo 2's fitted field has the wrong sign: the held-out matches say so.
    let mut fitted = truth.clone();
    fitted[2].params = truth[2].params.map(|v| -v);
    let v = check_fields(4, &fitted, &checks);
    assert!(v[0].accepted && v[1].accepted && v[3].accepted, "{v:?}");
    assert!(!v[2].accepted, "{:?}", v[2]);
    assert!(v[2].cost[0] > v[2].cost[1], "{:?}", v[2]);
    // Exact cameras: every true field is zero, and a zero field helps nothing.
    let zero = vec![PhotoField::zero(640, 480); 4];
    let checks = held_out_pairs(&zero, &mut rng, 400);
    assert!(check_fields(4, &zero, &checks).iter().all(|v| !v.accepted && v.checks > MIN_CHECKS));
    // Too few held-out equations cannot vouch for a field.
    assert!(check_fields(4, &truth, &checks[..6]).iter().all(|v| !v.accepted));
}

#[test]
fn a_field_needs_min_checks_equations_and_a_gain_of_five_percent_and_two_hundredths_of_a_pixel() {
    // Photo 1 is off by (4, −1) px, photo 0 is not; pairs between them, two equations each.
    let truth = [PhotoField::zero(640, 480), shift_field(4.0, -1.0)];
    let mut rng = Rng::new(11);
    let checks = held_out_pairs(&truth, &mut rng, 40);
    assert!(checks.len() >= 2 * MIN_CHECKS);
    let v = check_fields(2, &truth, &checks[..MIN_CHECKS]);
    assert!(v[1].accepted && v[1].checks == MIN_CHECKS, "{:?}", v[1]);
    assert!(v[1].cost[0] < 1e-9 && v[1].cost[1] > 1.0, "{:?}", v[1]);
    assert!(!v[0].accepted, "photo 0's zero field helps nothing: {:?}", v[0]);
    let v = check_fields(2, &truth, &checks[..MIN_CHECKS - 1]);
    assert!(!v[1].accepted && v[1].checks == MIN_CHECKS - 1, "{:?}", v[1]);
    // A true field 0.015 px from zero explains the checks exactly, but by less than 0.02 px:
    // not worth applying.
    let tiny = [PhotoField::zero(640, 480), shift_field(0.015, 0.0)];
    let checks = held_out_pairs(&tiny, &mut rng, 40);
    let v = check_fields(2, &tiny, &checks);
    assert!(!v[1].accepted && v[1].cost[0] < 1e-9 && v[1].cost[1] > 0.0, "{:?}", v[1]);
    // 0.1 px is: 5 % and 0.02 px below no field.
    let small = [PhotoField::zero(640, 480), shift_field(0.1, 0.0)];
    let checks = held_out_pairs(&small, &mut rng, 40);
    assert!(check_fields(2, &small, &checks)[1].accepted);
}

#[test]
fn wrong_held_out_equations_cost_the_cap_and_no_more() {
    let truth = [PhotoField::zero(640, 480), shift_field(2.0, 3.0)];
    let mut rng = Rng::new(12);
    let mut checks = held_out_pairs(&truth, &mut rng, 40);
    let n_true = checks.len();
    // Four wrong matches, 100 px off: each costs CHECK_CAP_PX, with the field or without it.
    for e in checks.iter_mut().take(4) {
        e.rhs += 100.0;
    }
    let v = check_fields(2, &truth, &checks);
    assert!((v[1].cost[0] - 4.0 * CHECK_CAP_PX / n_true as f64).abs() < 1e-9, "{:?}", v[1]);
    assert!(v[1].accepted, "{:?}", v[1]);
    // Capped per equation, in pixels: no field leaves |rhs| of each true one, capped.
    let zero = [[0.0; FIELD_PARAMS]; 2];
    let without: f64 = checks.iter().map(|e| e.residual(&zero).abs().min(CHECK_CAP_PX)).sum::<f64>() / n_true as f64;
    assert!((v[1].cost[1] - without).abs() < 1e-9, "{:?} vs {without}", v[1]);
}

#[test]
fn held_out_residuals_vanish_under_the_true_shifts_and_are_capped() {
    // Photo 1 is off by (2, -1) px, the reference (photo 0) by (0.5, 0.5); the match between
    // them (map: the reference's offsets doubled in x) measured what those leave.
    let truth = |k: usize, _: [f64; 2]| if k == 1 { [2.0, -1.0] } else { [0.5, 0.5] };
    let map = [[2.0, 0.0], [0.0, 1.0]];
    let target = [2.0 - 2.0 * 0.5, -1.0 - 0.5];
    let m = MatchRecord {
        photo: 1,
        reference: 0,
        pixel: [100.0, 80.0],
        ref_pixel: [120.0, 90.0],
        map,
        target,
        weight: 1.0,
        ref_weight: 1.0,
    };
    assert!(match_check(&m, &truth) < 1e-12);
    let none = |_: usize, _: [f64; 2]| [0.0, 0.0];
    assert!((match_check(&m, &none) - target[0].hypot(target[1])).abs() < 1e-12);
    let far = |k: usize, _: [f64; 2]| if k == 1 { [40.0, 0.0] } else { [0.0, 0.0] };
    assert_eq!(match_check(&m, &far), CHECK_CAP_PX);
    // The fit's rows say the same: coefficients · true parameters = target.
    let fields = [shift_field(0.5, 0.5), shift_field(2.0, -1.0)];
    let zero = [PhotoField::zero(640, 480); 2];
    for eq in m.equations(&zero) {
        let value: f64 = (0..2)
            .map(|side| {
                let k = eq.photos[side];
                if k == u32::MAX {
                    0.0
                } else {
                    (0..FIELD_PARAMS).map(|j| eq.coef[side][j] * fields[k as usize].params[j]).sum()
                }
            })
            .sum();
        assert!((value - eq.rhs).abs() < 1e-12, "{eq:?}");
    }
    // A silhouette sample: only the shift along the outline's normal counts.
    let s = SilhouetteSample { pixel: [50.0, 60.0], normal: [0.6, 0.8], offset: 1.0 };
    let along = |_: usize, _: [f64; 2]| [0.6, 0.8];
    assert!(outline_check(&s, 0, &along) < 1e-6);
    let across = |_: usize, _: [f64; 2]| [0.6 + 4.0, 0.8 - 3.0];
    assert!(outline_check(&s, 0, &across) < 1e-6);
    assert_eq!(outline_check(&s, 0, &|_, _| [10.0, 10.0]), CHECK_CAP_PX);
    assert_eq!(outline_check(&s, 0, &|_, _| [-10.0, -10.0]), CHECK_CAP_PX);
}
