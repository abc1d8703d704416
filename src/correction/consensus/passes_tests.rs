//! The matching passes on seeded image pairs whose true shift is known.

use super::super::test_scene::{Scene, constant_field};
use super::*;

fn no_shift(_: usize, _: [f64; 2]) -> [f64; 2] {
    [0.0, 0.0]
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// (median, worst) distance of the kept matches' targets from `s`.
fn target_errors(pass: &AnchorMatches, s: [f64; 2]) -> (f64, f64) {
    let mut e: Vec<f64> = pass.slots.iter().flatten().map(|m| distance(m.target, s)).collect();
    e.sort_by(f64::total_cmp);
    (e[e.len() / 2], *e.last().unwrap())
}

#[test]
fn the_coarse_pass_recovers_a_known_shift_and_the_fine_pass_refines_it() {
    let (seed, s) = (1, [5.0, -3.0]);
    let scene = Scene::shifted(&[[0.0, 0.0], s], seed);
    let (input, sizes, anchors) = (scene.input(), scene.sizes(), scene.anchors());
    assert_eq!(sizes.top_level, 2, "{sizes:?}");
    let spec = BlockSpec { half_block: sizes.half_block, radius: top_radius(sizes) };
    let mut limits = vec![sizes.search_px; 2];
    let pass = coarse_pass(&input, &anchors, &no_shift, sizes, spec, scene.params.flat_std, &[], &mut limits, None);
    let kept = pass.kept();
    assert!(kept * 10 >= anchors.len() * 8, "seed {seed}: {kept} of {} kept", anchors.len());
    assert_eq!((pass.per_photo[0], pass.per_photo[1], pass.saturated[1]), (0, kept, 0));
    let identity =
        |a: [[f64; 2]; 2]| (a[0][0] - 1.0).abs() + a[0][1].abs() + a[1][0].abs() + (a[1][1] - 1.0).abs() < 1e-9;
    assert!(pass.slots.iter().flatten().all(|m| m.photo == 1 && m.reference == 0 && identity(m.map)));
    // Photo 1 shows each point s from where the cameras put it: that is what its matches say,
    // to half a level-2 pixel (2 px) typically, one at worst.
    let (median, worst) = target_errors(&pass, s);
    assert!(median < 2.0 && worst < 4.0, "seed {seed}, shift {s:?}: median {median:.3} px, worst {worst:.3} px");
    assert_eq!(limits, vec![sizes.search_px; 2], "nothing saturated, nothing widened");
    // Around a field that moves photo 1 by s (nearly), full resolution: the matches find
    // what the field left, to a fraction of a pixel.
    let near = [s[0] + 0.6, s[1] - 0.4];
    let fields = [constant_field([0.0, 0.0]), constant_field(near)];
    let current = |k: usize, u: [f64; 2]| fields[k].eval(u);
    let spec = BlockSpec { half_block: sizes.half_block, radius: FINE_RADIUS };
    let fine = match_anchors(&input, &anchors, &current, 0, spec, scene.params.flat_std, &limits);
    assert!(fine.kept() * 10 >= anchors.len() * 8, "seed {seed}: {} kept", fine.kept());
    let (median, worst) = target_errors(&fine, s);
    // (0.27 / 0.76 px here: the window is resampled bilinearly at the field's sub-pixel
    // offset, and the parabola through the costs is biased by it.)
    assert!(median < 0.5 && worst < 1.5, "seed {seed}, fine: median {median:.4} px, worst {worst:.4} px");
}

#[test]
fn a_confident_match_beyond_the_limit_is_saturated_and_an_ambiguous_or_flat_one_is_not() {
    let s = [6.0, 0.0];
    let scene = Scene::shifted(&[[0.0, 0.0], s], 5);
    let (input, anchors) = (scene.input(), scene.anchors());
    let spec = BlockSpec { half_block: 4, radius: 8 };
    let flat_std = scene.params.flat_std;
    let wide = AnchorMatches::from_outcomes(
        1,
        2,
        match_outcomes(&input, &anchors, &no_shift, 0, spec, flat_std, &[16.0, 16.0], None),
    );
    assert!(wide.per_photo[1] * 10 >= anchors.len() * 8 && wide.saturated[1] == 0, "{:?}", wide.per_photo);
    // The same searches with a limit of 3 px: every confident minimum is now beyond it.
    let narrow = AnchorMatches::from_outcomes(
        1,
        2,
        match_outcomes(&input, &anchors, &no_shift, 0, spec, flat_std, &[3.0, 3.0], None),
    );
    assert_eq!(narrow.attempted, wide.attempted);
    assert_eq!((narrow.per_photo[1], narrow.kept()), (0, 0));
    assert_eq!(narrow.saturated[1], wide.per_photo[1]);
    assert!(saturates(narrow.attempted[1], narrow.saturated[1]));
    // Vertical stripes: every block repeats along the stripes, no minimum is distinct; the
    // searches are made, but none is kept or counted as saturated, however small the limit.
    let stripes = |_: usize, u: [f64; 2]| {
        let v = (0.5 + 0.3 * (std::f64::consts::TAU * u[0] / 9.0).cos()) as f32;
        [v, 0.8 * v, 0.6 * v]
    };
    let scene = Scene::new(&[[0.0, 0.0], s], &stripes);
    let input = scene.input();
    let striped = AnchorMatches::from_outcomes(
        1,
        2,
        match_outcomes(&input, &anchors, &no_shift, 0, spec, flat_std, &[1.0, 1.0], None),
    );
    assert_eq!(striped.attempted[1], anchors.len());
    assert_eq!((striped.saturated[1], striped.kept()), (0, 0));
    // A flat photo: no reference block is textured enough to search.
    let scene = Scene::new(&[[0.0, 0.0], s], &|_, _| [0.4, 0.5, 0.6]);
    let input = scene.input();
    let flat = AnchorMatches::from_outcomes(
        1,
        2,
        match_outcomes(&input, &anchors, &no_shift, 0, spec, flat_std, &[1.0, 1.0], None),
    );
    assert_eq!((flat.attempted[1], flat.saturated[1], flat.kept()), (0, 0, 0));
    assert_eq!(flat.slots.len(), anchors.len());
}

#[test]
fn a_search_restricted_to_some_photos_leaves_the_others_unasked() {
    let scene = Scene::shifted(&[[0.0, 0.0], [2.0, 1.0], [-3.0, 2.0]], 6);
    let (input, anchors) = (scene.input(), scene.anchors());
    let spec = BlockSpec { half_block: 4, radius: 6 };
    let only = [false, false, true];
    let outcomes = match_outcomes(&input, &anchors, &no_shift, 0, spec, 0.01, &[16.0; 3], Some(&only));
    assert_eq!(outcomes.len(), 2 * anchors.len());
    assert!(outcomes.iter().filter(|(k, _)| *k == 1).all(|(_, o)| matches!(o, Outcome::Unasked)));
    let pass = AnchorMatches::from_outcomes(2, 3, outcomes);
    assert_eq!((pass.attempted[1], pass.per_photo[1]), (0, 0));
    assert!(pass.per_photo[2] * 10 >= anchors.len() * 8, "{:?}", pass.per_photo);
    let (median, worst) = target_errors(&pass, [-3.0, 2.0]);
    assert!(median < 0.1 && worst < 0.5, "median {median:.4} px, worst {worst:.4} px");
}

#[test]
fn the_coarse_pass_widens_the_search_of_a_photo_whose_matches_saturate() {
    // 640 × 480: a 16 px search (±4 px at level 2), widened to 32 px; photo 1 is off by 18 px.
    let s = [18.0, 2.0];
    let scene = Scene::shifted(&[[0.0, 0.0], s], 7);
    let (input, sizes, anchors) = (scene.input(), scene.sizes(), scene.anchors());
    assert_eq!((sizes.search_px, sizes.widened_px, top_radius(sizes)), (16.0, 32.0, 4));
    let spec = BlockSpec { half_block: sizes.half_block, radius: top_radius(sizes) };
    let mut first = vec![sizes.search_px; 2];
    let once = AnchorMatches::from_outcomes(
        1,
        2,
        match_outcomes(&input, &anchors, &no_shift, sizes.top_level, spec, 0.01, &first, None),
    );
    assert!(saturates(once.attempted[1], once.saturated[1]), "{:?} of {:?}", once.saturated, once.attempted);
    let pass = coarse_pass(&input, &anchors, &no_shift, sizes, spec, 0.01, &[], &mut first, None);
    // Photo 1 (never a reference here) is widened; photo 0 keeps its limit.
    assert_eq!(first, vec![16.0, 32.0]);
    assert!(pass.kept() * 10 >= anchors.len() * 8, "{} kept", pass.kept());
    let (median, worst) = target_errors(&pass, s);
    assert!(median < 2.0 && worst < 4.0, "median {median:.3} px, worst {worst:.3} px");
    // An explicit search is not widened.
    let explicit = ResolvedSizes { widened_px: 0.0, ..sizes };
    let mut limits = vec![sizes.search_px; 2];
    let pass = coarse_pass(&input, &anchors, &no_shift, explicit, spec, 0.01, &[], &mut limits, None);
    assert_eq!(limits, vec![16.0, 16.0]);
    assert_eq!(pass.per_photo[1], once.per_photo[1]);
}

#[test]
fn saturation_counts_confident_minima_at_the_limit_and_needs_a_fifth_of_the_searches() {
    assert!(!saturates(19, 19), "fewer than 20 searches say nothing");
    assert!(!saturates(100, 20) && saturates(100, 21));
    let m = MatchRecord {
        photo: 1,
        reference: 0,
        pixel: [10.0, 10.0],
        ref_pixel: [12.0, 10.0],
        map: [[1.0, 0.0], [0.0, 1.0]],
        target: [1.0, 0.0],
        weight: 1.0,
        ref_weight: 1.0,
    };
    let outcomes = vec![
        (1, Outcome::Kept(m)),
        (1, Outcome::Saturated),
        (1, Outcome::Ambiguous),
        (2, Outcome::Skipped),
        (2, Outcome::Unasked),
        (2, Outcome::Kept(m)),
    ];
    let a = AnchorMatches::from_outcomes(3, 3, outcomes);
    assert_eq!(a.attempted, vec![0, 3, 1]);
    assert_eq!(a.saturated, vec![0, 1, 0]);
    assert_eq!(a.per_photo, vec![0, 1, 1]);
    assert_eq!(a.kept(), 2);
    assert_eq!(a.anchors().count(), 2);
    // Held-out and fitted anchors' equations: two rows per kept match, split by anchor.
    let zero = [PhotoField::zero(640, 480); 3];
    assert_eq!(a.fit_equations(&[false, true], &zero).len(), 2);
    assert_eq!(a.held_out_equations(&[false, true], &zero).len(), 2);
    assert_eq!(a.fit_equations(&[false, false], &zero).len(), 4);
}
