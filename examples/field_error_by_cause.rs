//! Which camera error the correction's fields miss, and where: the parallax scene of
//! `tests/correction_scenes.rs` (seed from the first argument, 19 by default) with one kind of
//! error at a time on top of the ordinary ones (centre shifts, principal points, the distortion's
//! k1, none), the applied fields' error against the true displacement split by where the point
//! is: grazing (the view ray within 17° of the tangent plane), seen by fewer than two photos, at
//! the foot or lip, and the rest. `cargo run --release --example field_error_by_cause [seed]`.
use photofuse::camera::{Camera, Distortion};
use photofuse::correction::{CorrectionMode, CorrectionParams};
use photofuse::fusion::project_colors;
use photofuse::projection::visibility::visible;
use photofuse::projection::{DepthBuffer, Photo, ProjectionParams};
use photofuse::synthetic::textured::{CameraErrors, TexturedSceneSpec, disturb_cameras, textured_scene};

fn main() {
    let seed: u64 = std::env::args().nth(1).map_or(19, |s| s.parse().unwrap());
    let scene = textured_scene(&TexturedSceneSpec {
        seed,
        n_theta: 384,
        n_z: 288,
        photos: 16,
        width: 640,
        height: 480,
        relief: (6, 0.12),
        distortion: Distortion::Radial { k1: -0.08, k2: 0.0 },
        ..Default::default()
    });
    let base = CameraErrors { seed: seed + 42, ..Default::default() };
    for (name, e) in [
        ("centre", CameraErrors { centre_shift: 0.02, ..base }),
        ("principal", CameraErrors { principal_px: 2.0, ..base }),
        ("k1", CameraErrors { k1_misfit: 0.03, ..base }),
        ("none", base),
    ] {
        let truth: Vec<Camera> = scene.photos.iter().map(|p| p.camera.clone()).collect();
        let cams = disturb_cameras(&truth, &e);
        let photos: Vec<Photo> =
            scene.photos.iter().zip(&cams).map(|(p, c)| Photo { camera: c.clone(), ..p.clone() }).collect();
        let params = ProjectionParams {
            correction: CorrectionParams { mode: CorrectionMode::Consensus, ..Default::default() },
            ..Default::default()
        };
        let f = project_colors(&scene.points, &scene.normals, Some(&scene.faces), &photos, &params).unwrap();
        let pc = &f.correction.as_ref().unwrap().photos;
        let mut buckets: [Vec<f64>; 4] = Default::default();
        let mut par: Vec<f64> = Vec::new();
        for k in 0..16 {
            let depth = DepthBuffer::rasterise_mesh(&truth[k], &scene.points, &scene.faces);
            let c = truth[k].centre();
            for (i, p) in scene.points.iter().enumerate().step_by(3) {
                let Some((v, _)) = visible(&truth[k], &depth, *p, 0.015) else { continue };
                let Some(u) = cams[k].project(*p) else { continue };
                let t = [v[0] - u[0], v[1] - u[1]];
                let (a, b) = (pc[k].field.eval(u), pc[k].local.eval(u));
                let fa = [a[0] + b[0], a[1] + b[1]];
                let pa = pc[k].field.eval(u);
                let err = (fa[0] - t[0]).hypot(fa[1] - t[1]);
                par.push((pa[0] - t[0]).hypot(pa[1] - t[1]));
                let n = scene.normals[i];
                let d = [c[0] - p[0], c[1] - p[1], c[2] - p[2]];
                let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let cos = (n[0] as f64 * d[0] + n[1] as f64 * d[1] + n[2] as f64 * d[2]) / l;
                let obs = f.n_photos[i];
                let b = if cos < 0.3 {
                    0
                } else if obs < 2 {
                    1
                } else if p[2] < 0.15 || p[2] > 1.85 {
                    2
                } else {
                    3
                };
                buckets[b].push(err);
            }
        }
        let q = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            if v.is_empty() { (0, 0.0, 0.0) } else { (v.len(), v[v.len() / 2], v[v.len() * 95 / 100]) }
        };
        let names = ["grazing(cos<0.3)", "seen by <2", "foot/lip z", "rest"];
        let (n, m, p95) = q(&mut par);
        println!("{name}: parametric field only: {n} pts, median {m:.2} p95 {p95:.2} px");
        for (b, v) in buckets.iter_mut().enumerate() {
            let (n, m, p95) = q(v);
            println!("{name}:   {}: {n} pts, median {m:.2} p95 {p95:.2} px", names[b]);
        }
        let acc: Vec<(bool, bool)> = pc.iter().map(|p| (p.accepted, p.local_accepted)).collect();
        println!("{name}: verdicts {acc:?}");
    }
}
