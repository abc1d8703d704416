//! Local grids on seeded match records whose residual fields are known.

use super::super::test_scene::constant_field;
use super::*;
use crate::correction::Observations;
use crate::synthetic::Rng;

const BLOCK: f64 = 9.0;

/// A smooth residual field (pixels) of each photo: 0 and 1 differ, 2 is minus their sum, so the
/// three fields' mean is zero wherever the photos see a point at the same pixel.
fn zero_mean_truth(k: usize, u: [f64; 2]) -> [f64; 2] {
    let a = [1.2 * (std::f64::consts::PI * u[0] / 640.0).sin(), 0.8 * (std::f64::consts::PI * u[1] / 480.0).cos()];
    let b = [0.5 * (u[1] / 480.0 - 0.5), -0.9 * (2.0 * u[0] / 640.0 - 1.0).powi(2)];
    match k {
        0 => a,
        1 => b,
        _ => [-a[0] - b[0], -a[1] - b[1]],
    }
}

/// `n` anchors of three photos (the reference cycles through them): each match says what
/// `fields` + `truth` leave between the photo and the reference. With `same_pixel` every photo
/// sees an anchor at one pixel, otherwise each at its own (seeded).
fn records(
    n: usize,
    fields: &[PhotoField],
    truth: &dyn Fn(usize, [f64; 2]) -> [f64; 2],
    same_pixel: bool,
    seed: u64,
) -> (AnchorMatches, Vec<bool>) {
    let mut rng = Rng::new(seed);
    let total = |k: usize, u: [f64; 2]| {
        let (f, l) = (fields[k].eval(u), truth(k, u));
        [f[0] + l[0], f[1] + l[1]]
    };
    let mut slots = Vec::new();
    for j in 0..n {
        let r = j % 3;
        let pick = |rng: &mut Rng| [rng.range(24.0, 616.0), rng.range(24.0, 456.0)];
        let u_r = pick(&mut rng);
        for k in (0..3).filter(|&k| k != r) {
            let u_k = if same_pixel { u_r } else { pick(&mut rng) };
            let map = [[1.0, 0.0], [0.0, 1.0]];
            let (e_k, e_r) = (total(k, u_k), total(r, u_r));
            slots.push(Some(MatchRecord {
                photo: k as u32,
                reference: r as u32,
                pixel: u_k,
                ref_pixel: u_r,
                map,
                target: [e_k[0] - e_r[0], e_k[1] - e_r[1]],
                weight: 1.0,
                ref_weight: 1.0,
            }));
        }
    }
    let held_out = (0..n).map(|j| j % HOLD_OUT == HOLD_OUT - 1).collect();
    let pass = AnchorMatches { others: 2, slots, attempted: vec![0; 3], saturated: vec![0; 3], per_photo: vec![0; 3] };
    (pass, held_out)
}

fn held_records<'a>(pass: &'a AnchorMatches, held_out: &[bool]) -> Vec<&'a MatchRecord> {
    pass.anchors().zip(held_out).filter(|(_, h)| **h).flat_map(|(c, _)| c.iter().flatten()).collect()
}

/// Mean capped residual of `held` under `fields` + `locals`.
fn held_cost(held: &[&MatchRecord], fields: &[PhotoField], locals: &[LocalField]) -> f64 {
    let shift = |k: usize, u: [f64; 2]| {
        let (a, b) = (fields[k].eval(u), locals[k].eval(u));
        [a[0] + b[0], a[1] + b[1]]
    };
    held.iter().map(|m| match_check(m, &shift)).sum::<f64>() / held.len() as f64
}

fn no_input(obs: &Observations) -> CorrectionInput<'_> {
    CorrectionInput {
        points: &[],
        normals: &[],
        cameras: &[],
        photos: &[],
        observations: obs,
        silhouettes: &[],
        gains: &[],
        blended: &[],
    }
}

#[test]
fn fitted_grids_recover_a_known_smooth_residual_on_top_of_the_parametric_fields() {
    for seed in [1, 2, 3] {
        let fields = [constant_field([2.0, 1.0]), constant_field([-1.0, 0.5]), constant_field([0.0, -3.0])];
        let (pass, held_out) = records(900, &fields, &zero_mean_truth, true, seed);
        let zero = vec![LocalField::zero(); 3];
        let locals = fit_locals(&pass, &held_out, &fields, &zero, &[], BLOCK, LOCAL_GAUGE_WEIGHT);
        let mut worst = 0.0f64;
        let mut rng = Rng::new(100 + seed);
        for k in 0..3 {
            assert!(locals[k].nx >= 2 && locals[k].ny >= 2, "photo {k}: {:?}", (locals[k].nx, locals[k].ny));
            for _ in 0..200 {
                let u = [rng.range(60.0, 580.0), rng.range(60.0, 420.0)];
                let (got, want) = (locals[k].eval(u), zero_mean_truth(k, u));
                worst = worst.max((got[0] - want[0]).hypot(got[1] - want[1]));
            }
        }
        assert!(worst < 0.1, "seed {seed}: worst error {worst:.3} px of a field up to 2 px");
        // What the fit did not see is explained too.
        let held = held_records(&pass, &held_out);
        let (before, after) = (held_cost(&held, &fields, &zero), held_cost(&held, &fields, &locals));
        assert!(before > 0.8 && after < 0.05, "seed {seed}: held-out {before:.3} -> {after:.3} px");
    }
}

#[test]
fn the_local_gauge_is_weakened_only_where_the_held_out_matches_confirm_it() {
    // Every photo has the same warp W (a lens's, say): its mean over a point's photos is not
    // zero, which a gauge as strong as a match holds back; a weaker one lets the grids follow.
    let warp = |_: usize, u: [f64; 2]| [1.5 + (std::f64::consts::PI * u[0] / 640.0).sin(), 1.0 - u[1] / 480.0];
    let fields = vec![PhotoField::zero(640, 480); 3];
    let (pass, held_out) = records(900, &fields, &warp, false, 4);
    let zero = vec![LocalField::zero(); 3];
    let strong = fit_locals(&pass, &held_out, &fields, &zero, &[], BLOCK, LOCAL_GAUGE_WEIGHT);
    let held = held_records(&pass, &held_out);
    let obs = Observations::new(0, 1);
    let input = no_input(&obs);
    let (chosen, weight) = weaker_local_gauge(&input, &pass, &held_out, &held, &fields, strong.clone(), BLOCK);
    assert!((WEAKEST_LOCAL_GAUGE * 0.999..LOCAL_GAUGE_WEIGHT).contains(&weight), "weight {weight}");
    let (cost_strong, cost_chosen) = (held_cost(&held, &fields, &strong), held_cost(&held, &fields, &chosen));
    assert!(cost_chosen < (1.0 - GAUGE_STEP_GAIN) * cost_strong, "{cost_strong:.4} -> {cost_chosen:.4} px");
    // The grids at that weight are the ones a fit at that weight gives (from the strong ones).
    assert!(chosen.iter().zip(&strong).any(|(a, b)| a != b));
    // Too few held-out matches to confirm it: the gauge stays, the grids are kept as they were.
    let (kept, weight) =
        weaker_local_gauge(&input, &pass, &held_out, &held[..MIN_CHECKS - 1], &fields, strong.clone(), BLOCK);
    assert_eq!((weight, &kept), (LOCAL_GAUGE_WEIGHT, &strong));
    // A residual whose mean is zero at every point: the strong gauge already fits it; a weaker
    // one cannot fit the held-out matches better by the step's gain.
    let (pass, held_out) = records(900, &fields, &zero_mean_truth, true, 5);
    let strong = fit_locals(&pass, &held_out, &fields, &zero, &[], BLOCK, LOCAL_GAUGE_WEIGHT);
    let held = held_records(&pass, &held_out);
    let (chosen, weight) = weaker_local_gauge(&input, &pass, &held_out, &held, &fields, strong.clone(), BLOCK);
    assert_eq!((weight, &chosen), (LOCAL_GAUGE_WEIGHT, &strong));
}

#[test]
fn a_grid_is_kept_only_where_it_explains_the_held_out_matches() {
    // Photos 0 and 1 are off by a and −a (a smooth field), photo 2 is where the cameras put it.
    let a = |u: [f64; 2]| {
        [1.2 * (std::f64::consts::PI * u[0] / 640.0).sin(), 0.8 * (std::f64::consts::PI * u[1] / 480.0).cos()]
    };
    let truth = |k: usize, u: [f64; 2]| match k {
        0 => a(u),
        1 => a(u).map(|v| -v),
        _ => [0.0, 0.0],
    };
    let fields = vec![PhotoField::zero(640, 480); 3];
    let (pass, held_out) = records(900, &fields, &truth, true, 6);
    let held = held_records(&pass, &held_out);
    // Grids holding the truth at their nodes for photos 0 and 1; for photo 2 one holding a bump
    // it does not have.
    let grid = |f: &dyn Fn([f64; 2]) -> [f64; 2]| {
        let (nx, ny, spacing) = (12, 9, 60.0);
        let values = (0..ny)
            .flat_map(|j| (0..nx).map(move |i| (i, j)))
            .map(|(i, j)| f([i as f64 * spacing, j as f64 * spacing]))
            .collect();
        LocalField { origin: [0.0, 0.0], spacing, nx, ny, values }
    };
    let bump = |u: [f64; 2]| {
        let r2 = ((u[0] - 320.0).powi(2) + (u[1] - 240.0).powi(2)) / 150.0f64.powi(2);
        [1.5 * (-r2).exp(), -(-r2).exp()]
    };
    let locals = vec![grid(&|u| truth(0, u)), grid(&|u| truth(1, u)), grid(&bump)];
    let (applied, verdicts) = check_locals(&no_input(&Observations::new(0, 1)), &held, &fields, locals.clone());
    for k in 0..2 {
        let v = verdicts[k];
        assert!(v.accepted && v.check_px[0] < 0.95 * v.check_px[1] - 0.02, "photo {k}: {v:?}");
        assert_eq!(applied[k], locals[k]);
        assert_eq!((v.nodes, v.spacing_px), (12 * 9, 60.0));
    }
    let v = verdicts[2];
    assert!(!v.accepted && v.check_px[0] > v.check_px[1], "photo 2: {v:?}");
    assert_eq!(applied[2].nx, 0, "photo 2 keeps no grid");
    // A photo without a grid has nothing to check; too few held-out matches vouch for nothing.
    let (_, verdicts) = check_locals(
        &no_input(&Observations::new(0, 1)),
        &held,
        &fields,
        vec![LocalField::zero(), locals[1].clone(), locals[2].clone()],
    );
    assert_eq!(verdicts[0], LocalVerdict::default());
    let involving_1: Vec<&MatchRecord> =
        held.iter().copied().filter(|m| m.photo == 1 || m.reference == 1).take(MIN_CHECKS - 1).collect();
    let (applied, verdicts) = check_locals(&no_input(&Observations::new(0, 1)), &involving_1, &fields, locals.clone());
    assert!(!verdicts[1].accepted && applied[1].nx == 0, "{:?}", verdicts[1]);
}
