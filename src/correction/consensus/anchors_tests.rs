//! Anchors: which points are picked, their surface frames, the gauge written at them and the
//! regions of each photo the consensus reads.

use super::super::test_scene::{Scene, constant_field};
use super::*;
use crate::correction::{AnchorPlacement, Observation, Observations, StoredPhoto};
use crate::synthetic::textured::ring_cameras;

/// `pick_anchors` with the default (stride) placement and at most `max` anchors.
fn pick_stride(input: &CorrectionInput<'_>, max: usize) -> Vec<u32> {
    let params = CorrectionParams { max_anchors: max, ..CorrectionParams::default() };
    pick_anchors(input, &params, params.sizes(1000.0))
}

#[test]
fn anchors_are_an_even_sample_of_the_points_two_photos_see() {
    // Point i is seen by (i % 3) photos: 0, 1, 2, 0, 1, 2, ...
    let n = 300;
    let mut obs = Observations::new(n, 3);
    for (i, slots) in obs.slots_mut().enumerate() {
        for (k, slot) in slots.iter_mut().enumerate().take(i % 3) {
            *slot = Observation { photo: k as u16, weight: 1.0, pixel: [10.0, 10.0], edge_px: Observation::FAR };
        }
    }
    obs.finish();
    let points = vec![[0.0; 3]; n];
    let input = CorrectionInput {
        points: &points,
        normals: &[],
        cameras: &[],
        photos: &[],
        observations: &obs,
        silhouettes: &[],
        gains: &[],
        blended: &[],
    };
    let eligible: Vec<u32> = (0..n as u32).filter(|i| i % 3 == 2).collect();
    assert_eq!(pick_stride(&input, 1000), eligible, "all of them when there are fewer than asked");
    assert_eq!(pick_stride(&input, eligible.len()), eligible);
    // At most `max`, every ⌈100 / 30⌉ = 4th of the 100 eligible, from the first.
    let some = pick_stride(&input, 30);
    assert_eq!(some, eligible.iter().copied().step_by(4).collect::<Vec<_>>());
    assert_eq!(some.len(), 25);
    assert_eq!(pick_stride(&input, 1), vec![2]);
    assert_eq!(pick_stride(&input, 0), vec![2], "a maximum of 0 is read as 1");
}

/// A 160 × 120 grid of points, each seen by photos 0 and 1 of 640 × 480 at the same pixel
/// (4 px apart), blended grey except where `textured` says: a checkerboard of 8 px squares.
fn grid_input(textured: impl Fn(f32, f32) -> bool) -> (Vec<[f64; 3]>, Observations, Vec<[f32; 3]>) {
    let (w, h) = (160, 120);
    let points = vec![[0.0; 3]; w * h];
    let mut obs = Observations::new(w * h, 2);
    let mut blended = Vec::with_capacity(w * h);
    for (i, slots) in obs.slots_mut().enumerate() {
        let pixel = [(4 * (i % w) + 2) as f32, (4 * (i / w) + 2) as f32];
        for (k, slot) in slots.iter_mut().enumerate() {
            *slot = Observation { photo: k as u16, weight: 1.0, pixel, edge_px: Observation::FAR };
        }
        let checker = ((pixel[0] / 8.0) as i32 + (pixel[1] / 8.0) as i32) % 2 == 0;
        blended.push(if textured(pixel[0], pixel[1]) && checker { [0.9; 3] } else { [0.4; 3] });
    }
    obs.finish();
    (points, obs, blended)
}

#[test]
fn moved_anchors_keep_the_stride_on_texture_and_move_flat_ones_to_the_nearest_texture() {
    let cameras = ring_cameras(2, 640, 480);
    let params = |anchor_placement| CorrectionParams {
        mode: crate::correction::CorrectionMode::Consensus,
        max_anchors: 2400,
        anchor_placement,
        ..Default::default()
    };
    let sizes = params(AnchorPlacement::Moved).sizes(800.0);
    let pick = |input: &CorrectionInput<'_>, placement| pick_anchors(input, &params(placement), sizes);
    // Textured everywhere: the stride, point for point.
    let (points, obs, blended) = grid_input(|_, _| true);
    let input = CorrectionInput {
        points: &points,
        normals: &[],
        cameras: &cameras,
        photos: &[],
        observations: &obs,
        silhouettes: &[],
        gains: &[],
        blended: &blended,
    };
    let stride = pick(&input, AnchorPlacement::Stride);
    assert_eq!(stride.len(), 2400, "every 8th of 19 200");
    // On texture nothing moves, but at the photo's border, where a block's gradients are
    // not covered (a coarse pixel from the edge).
    let moved = pick(&input, AnchorPlacement::Moved);
    assert_eq!(moved.len(), stride.len());
    let inner = |i: &u32| {
        let p = obs.of(*i as usize)[0].pixel;
        let m = (1u32 << sizes.top_level) as f32;
        p[0] > m && p[1] > m && p[0] < 640.0 - m && p[1] < 480.0 - m
    };
    let changed: Vec<u32> = stride.iter().copied().filter(|i| inner(i) && !moved.contains(i)).collect();
    assert!(
        changed.is_empty(),
        "{} anchors inside the photo moved on texture, the first {:?}",
        changed.len(),
        changed.first()
    );

    // Grey everywhere: nothing to move to.
    let (points, obs, blended) = grid_input(|_, _| false);
    let input = CorrectionInput { points: &points, observations: &obs, blended: &blended, ..input };
    assert_eq!(pick(&input, AnchorPlacement::Moved), stride);

    // Textured only in a square patch (x in 240..400 px, y in 160..320): the stride's anchors
    // on it stay, flat ones near it move onto it, and those beyond reach stay.
    let patch = |x: f32, y: f32| (240.0..400.0).contains(&x) && (160.0..320.0).contains(&y);
    let (points, obs, blended) = grid_input(patch);
    let input = CorrectionInput { points: &points, observations: &obs, blended: &blended, ..input };
    let moved = pick(&input, AnchorPlacement::Moved);
    let pixel = |i: u32| obs.of(i as usize)[0].pixel;
    let on_patch = |i: u32| patch(pixel(i)[0], pixel(i)[1]);
    let reach = (MOVE_CELLS + 1) as f32 * (2 * sizes.half_block + 1) as f32;
    let far = |i: u32| {
        let p = pixel(i);
        let d = |v: f32, lo: f32, hi: f32| (lo - v).max(v - hi).max(0.0);
        d(p[0], 240.0, 400.0).max(d(p[1], 160.0, 320.0)) > reach
    };
    assert_eq!(moved.len(), stride.len(), "as many anchors as the stride, all different");
    for &i in stride.iter().filter(|&&i| on_patch(i) || far(i)) {
        assert!(moved.contains(&i), "anchor {i} at {:?} was moved", pixel(i));
    }
    let gone: Vec<u32> = stride.iter().copied().filter(|i| !moved.contains(i)).collect();
    let arrived: Vec<u32> = moved.iter().copied().filter(|i| !stride.contains(i)).collect();
    assert_eq!(gone.len(), arrived.len());
    assert!(gone.len() >= 100, "only {} flat anchors moved", gone.len());
    assert!(gone.iter().all(|&i| !on_patch(i) && !far(i)), "only flat anchors within reach move");
    // On the patch, or within two coarse pixels of it, where the fine block reaches it.
    let margin = 2.0 * (1u32 << sizes.top_level) as f32;
    let by_patch = |i: u32| {
        let p = pixel(i);
        (240.0 - margin..400.0 + margin).contains(&p[0]) && (160.0 - margin..320.0 + margin).contains(&p[1])
    };
    assert!(arrived.iter().all(|&i| by_patch(i)), "every moved anchor lies on the patch");
}

#[test]
fn the_tangent_basis_is_orthonormal_and_normal_to_the_surface() {
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    for n in [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.3, -2.0, 0.5], [-1.0, 1.0, 1.0]] {
        let (t1, t2) = tangent_basis(n).expect("a basis");
        let len = dot(n, n).sqrt();
        let n = n.map(|v| v / len);
        for (a, b, want) in [(t1, t1, 1.0), (t2, t2, 1.0), (t1, t2, 0.0), (t1, n, 0.0), (t2, n, 0.0)] {
            assert!((dot(a, b) - want).abs() < 1e-12, "n {n:?}: {a:?} · {b:?}");
        }
    }
    assert!(tangent_basis([0.0; 3]).is_none());
    assert!(tangent_basis([f64::NAN, 0.0, 1.0]).is_none());
}

#[test]
fn the_jacobian_predicts_small_steps_and_the_local_map_carries_one_photo_s_offsets_into_another_s() {
    let cams = ring_cameras(8, 640, 480);
    // A point on the vase's surface facing camera 0, and the tangent plane there.
    let c0 = cams[0].centre();
    let r = c0[0].hypot(c0[1]);
    let p = [0.7 * c0[0] / r, 0.7 * c0[1] / r, 0.95];
    let normal = [c0[0] / r, c0[1] / r, 0.0];
    let t = tangent_basis(normal).unwrap();
    let j0 = jacobian(&cams[0], p, t, 1e-4).expect("camera 0 sees the point");
    let j1 = jacobian(&cams[1], p, t, 1e-4).expect("camera 1 sees the point");
    // A step of (a, b) along the tangents moves the pixel by J (a, b), to first order.
    let (a, b) = (2e-3, -1e-3);
    let q = [p[0] + a * t.0[0] + b * t.1[0], p[1] + a * t.0[1] + b * t.1[1], p[2] + a * t.0[2] + b * t.1[2]];
    let (u0, u1) = (cams[0].project(p).unwrap(), cams[0].project(q).unwrap());
    for row in 0..2 {
        let predicted = j0[row][0] * a + j0[row][1] * b;
        assert!((u1[row] - u0[row] - predicted).abs() < 1e-3, "row {row}: {} vs {predicted}", u1[row] - u0[row]);
    }
    // inverse(J) J = I; a singular matrix has none.
    let inv = inverse(j0).unwrap();
    for (r, c) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
        let v = inv[r][0] * j0[0][c] + inv[r][1] * j0[1][c];
        assert!((v - if r == c { 1.0 } else { 0.0 }).abs() < 1e-9, "({r}, {c}): {v}");
    }
    assert!(inverse([[1.0, 2.0], [2.0, 4.0]]).is_none());
    // The map from camera 0's pixel offsets to camera 1's is J1 J0⁻¹; the identity onto itself.
    let m = local_map(j0, j1).expect("the views are alike");
    for (r, c) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
        let want = j1[r][0] * inv[0][c] + j1[r][1] * inv[1][c];
        assert!((m[r][c] - want).abs() < 1e-9);
    }
    let id = local_map(j0, j0).unwrap();
    assert!((id[0][0] - 1.0).abs() < 1e-12 && id[0][1].abs() < 1e-12 && (id[1][1] - 1.0).abs() < 1e-12);
    // Scales more than 2× apart (area 4×), a mirrored view or a grazing one: no map.
    let scaled = j0.map(|row| row.map(|v| 2.1 * v));
    assert!(local_map(j0, scaled).is_none());
    assert!(local_map(j0, j0.map(|row| row.map(|v| 1.9 * v))).is_some());
    assert!(local_map(j0, [[j0[0][1], j0[0][0]], [j0[1][1], j0[1][0]]]).is_none());
    assert!(local_map(j0, [[1.0, 1.0], [1.0, 1.0]]).is_none());
}

#[test]
fn the_tangent_basis_and_jacobians_of_a_fronto_parallel_plane_are_exact_and_the_maps_round_trip() {
    // Identical cameras looking straight at a plane at depth 4 with f = 600: the projection is
    // linear on the plane, J = 150 · (t1, t2) in the image axes, and the map between two photos
    // is the identity.
    let scene = Scene::shifted(&[[0.0, 0.0], [1.0, 0.0]], 1);
    let input = scene.input();
    for i in [0, 17, 400, scene.points.len() - 1] {
        let frame = anchor_frame(&input, i).expect("a frame");
        let (t1, t2) = frame.tangent;
        assert!(t1[2].abs() < 1e-12 && t2[2].abs() < 1e-12, "the tangents lie in the plane z = 4");
        for (r, c) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            let want = 150.0 * [t1, t2][c][r];
            assert!((frame.j_ref[r][c] - want).abs() < 1e-6, "J[{r}][{c}] {} vs {want}", frame.j_ref[r][c]);
        }
        let j1 = jacobian(&input.cameras[1], input.points[i], frame.tangent, frame.eps).unwrap();
        let m = local_map(frame.j_ref, j1).unwrap();
        for (r, c) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            assert!((m[r][c] - if r == c { 1.0 } else { 0.0 }).abs() < 1e-9);
        }
        // The step: one pixel of the reference at the point's distance.
        let p = input.points[i];
        let dist = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        assert!((frame.eps - dist / 600.0).abs() < 1e-12, "{}", frame.eps);
    }
    // Two different views: the map from a to b and the one from b to a are inverses, and the
    // inverse of the inverse is the matrix.
    let cams = ring_cameras(8, 640, 480);
    let c0 = cams[0].centre();
    let r = c0[0].hypot(c0[1]);
    let p = [0.7 * c0[0] / r, 0.7 * c0[1] / r, 0.95];
    let t = tangent_basis([c0[0] / r, c0[1] / r, 0.0]).unwrap();
    let (j0, j1) = (jacobian(&cams[0], p, t, 1e-4).unwrap(), jacobian(&cams[1], p, t, 1e-4).unwrap());
    let (ab, ba) = (local_map(j0, j1).unwrap(), local_map(j1, j0).unwrap());
    for (r, c) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
        let v = ab[r][0] * ba[0][c] + ab[r][1] * ba[1][c];
        assert!((v - if r == c { 1.0 } else { 0.0 }).abs() < 1e-9, "({r}, {c}): {v}");
        let back = inverse(inverse(j0).unwrap()).unwrap();
        assert!((back[r][c] - j0[r][c]).abs() < 1e-9 * j0[r][c].abs().max(1.0));
    }
}

/// The value of gauge row `row` under `fields`.
fn gauge_value(row: &GaugeRow, fields: &[PhotoField]) -> f64 {
    let params: Vec<[f64; FIELD_PARAMS]> = fields.iter().map(|f| f.params).collect();
    row.residual(&params)
}

#[test]
fn the_gauge_is_the_weighted_mean_of_an_anchor_s_photos_fields_in_its_reference_s_frame() {
    let scene = Scene::shifted(&[[0.0, 0.0], [0.0, 0.0]], 2);
    let input = scene.input();
    let anchors = scene.anchors();
    let held: Vec<bool> = (0..anchors.len()).map(|j| j % HOLD_OUT == HOLD_OUT - 1).collect();
    let zero = vec![PhotoField::zero(640, 480); 2];
    let rows = gauge_rows(&input, &anchors, &held, &zero);
    // Two rows (x, y) per fitted anchor, none for the held-out ones.
    assert_eq!(rows.len(), 2 * held.iter().filter(|h| !**h).count());
    assert!(rows.iter().all(|r| r.weight == GAUGE_WEIGHT && r.terms.len() == 2));
    // Photo 0 (weight 1) moved by a, photo 1 (weight 0.9) by b: the rows hold (a + 0.9 b) / 1.9.
    let (a, b) = ([3.0, -1.0], [-2.0, 4.0]);
    let fields = [constant_field(a), constant_field(b)];
    let mean = [(a[0] + 0.9 * b[0]) / 1.9, (a[1] + 0.9 * b[1]) / 1.9];
    for pair in rows.chunks(2) {
        for (axis, row) in pair.iter().enumerate() {
            let v = gauge_value(row, &fields);
            assert!((v - mean[axis]).abs() < 1e-6, "axis {axis}: {v} vs {}", mean[axis]);
        }
    }
    // Fields whose weighted mean is zero satisfy every row.
    let balanced = [constant_field([0.9 * 2.0, -0.9]), constant_field([-2.0, 1.0])];
    // (to f32 rounding: the observations' weights are f32)
    assert!(rows.iter().all(|r| gauge_value(r, &balanced).abs() < 1e-6));
}

#[test]
fn the_gauge_maps_each_photo_s_field_into_the_reference_s_frame() {
    // Two ring cameras see points of a surface; photo 1's displacement A v (A: the local map
    // from the reference's pixel offsets to photo 1's) is the reference's v seen from photo 1,
    // so the gauge's mean, in the reference's frame, is v.
    let cams = ring_cameras(8, 640, 480);
    let c0 = cams[0].centre();
    let r = c0[0].hypot(c0[1]);
    let normal = [c0[0] / r, c0[1] / r, 0.0];
    let points: Vec<[f64; 3]> = (0..6).map(|i| [0.7 * c0[0] / r, 0.7 * c0[1] / r, 0.8 + 0.06 * i as f64]).collect();
    let mut obs = Observations::new(points.len(), 2);
    for (slots, p) in obs.slots_mut().zip(&points) {
        for (k, slot) in slots.iter_mut().enumerate() {
            let u = cams[k].project(*p).unwrap();
            *slot = Observation {
                photo: k as u16,
                weight: [1.0, 0.5][k],
                pixel: [u[0] as f32, u[1] as f32],
                edge_px: Observation::FAR,
            };
        }
    }
    obs.finish();
    let normals = vec![[normal[0] as f32, normal[1] as f32, 0.0]; points.len()];
    let cameras = [cams[0].clone(), cams[1].clone()];
    let input = CorrectionInput {
        points: &points,
        normals: &normals,
        cameras: &cameras,
        photos: &[],
        observations: &obs,
        silhouettes: &[],
        gains: &[],
        blended: &[],
    };
    let zero = vec![PhotoField::zero(640, 480); 2];
    let anchors: Vec<u32> = (0..points.len() as u32).collect();
    let rows = gauge_rows(&input, &anchors, &vec![false; anchors.len()], &zero);
    assert_eq!(rows.len(), 2 * anchors.len());
    let v = [1.5, -0.5];
    for (i, pair) in rows.chunks(2).enumerate() {
        let frame = anchor_frame(&input, i).unwrap();
        let j1 = jacobian(&cams[1], points[i], frame.tangent, frame.eps).unwrap();
        let a = local_map(frame.j_ref, j1).unwrap();
        let off_identity = (a[0][0] - 1.0).abs() + a[0][1].abs() + a[1][0].abs() + (a[1][1] - 1.0).abs();
        assert!(off_identity > 0.05, "the views differ: {a:?}");
        let av = [a[0][0] * v[0] + a[0][1] * v[1], a[1][0] * v[0] + a[1][1] * v[1]];
        let fields = [constant_field(v), constant_field(av)];
        for (axis, row) in pair.iter().enumerate() {
            let got = gauge_value(row, &fields);
            assert!((got - v[axis]).abs() < 1e-6, "anchor {i}, axis {axis}: {got} vs {}", v[axis]);
        }
    }
}

#[test]
fn copies_holding_only_the_anchor_footprints_give_the_fit_the_whole_photos_give_it() {
    let scene = Scene::shifted(&[[0.0, 0.0], [4.0, -2.5], [-3.0, 1.5]], 3);
    let params = CorrectionParams { max_anchors: 300, ..scene.params.clone() };
    let sizes = scene.sizes();
    let input = scene.input();
    let footprints = anchor_footprints(&input, &params, sizes);
    assert_eq!(footprints.len(), 3);
    let anchors = pick_anchors(&input, &params, sizes);
    // Each anchor reads its observation in every photo at full resolution, and (textured, not
    // grazing: all here) at the top level.
    for f in &footprints {
        assert_eq!(f.len(), 2 * anchors.len());
        assert_eq!(f.iter().filter(|f| f.level == sizes.top_level).count(), anchors.len());
    }
    let blocks: Vec<StoredPhoto> = scene
        .images
        .iter()
        .zip(&footprints)
        .map(|(img, f)| StoredPhoto::new_blocks(img, [0, 0, 640, 480], sizes.top_level, f))
        .collect();
    let whole_bytes: usize = scene.photos.iter().map(|p| p.bytes()).sum();
    let block_bytes: usize = blocks.iter().map(|p| p.bytes()).sum();
    assert!(block_bytes < whole_bytes, "{block_bytes} of {whole_bytes} bytes");
    let with_blocks = CorrectionInput { photos: &blocks, ..input };
    let whole = correct_consensus(&input, &params, sizes);
    let partial = correct_consensus(&with_blocks, &params, sizes);
    assert!(whole.matches > 0);
    assert_eq!(whole.fields, partial.fields);
    assert_eq!(whole.matches, partial.matches);
    assert_eq!(whole.photos, partial.photos);
    // The fields found the shifts of photos 1 and 2 relative to photo 0 (the gauge holds their
    // mean): the differences at the centre are the true ones.
    let at = |k: usize| whole.fields[k].eval([320.0, 240.0]);
    for (k, s) in [(1, [4.0, -2.5]), (2, [-3.0, 1.5])] {
        let d = [at(k)[0] - at(0)[0], at(k)[1] - at(0)[1]];
        assert!((d[0] - s[0]).hypot(d[1] - s[1]) < 0.1, "photo {k}: {d:?} vs {s:?}");
    }
}
