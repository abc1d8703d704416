//! Unit tests of [`super`]'s small functions (the check and the saturation count are tested in
//! the file itself): the shift applied, the tangent frame and the local maps between photos,
//! and the held-out residuals.

use super::*;
use crate::correction::SilhouetteSample;
use crate::synthetic::textured::ring_cameras;

fn shift_field(dx: f64, dy: f64) -> PhotoField {
    let mut f = PhotoField::zero(640, 480);
    f.params[0] = dx;
    f.params[3] = dy;
    f
}

fn obs(u: f32, v: f32) -> super::super::Observation {
    super::super::Observation { photo: 0, weight: 1.0, pixel: [u, v] }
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
}
