//! Texture atlases against ground truth made here: meshes built in code (a sphere, an open vase,
//! a sphere with holes, a non-manifold mesh with duplicated vertices and degenerate faces, a
//! coarse mesh of a finely striped shape), coloured through `texture::build`'s callback by an
//! analytic function of the 3D position, then read back through the UVs (bilinear) at seeded
//! random surface points and compared with the function.

use photofuse::camera::{Camera, Distortion, Intrinsics, Pose};
use photofuse::io::textured_mesh::{AtlasPixels, TexturedMesh};
use photofuse::texture::{self, TextureParams, TextureStats};

type Mesh = (Vec<[f64; 3]>, Vec<[u32; 3]>);

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The analytic colour: a smooth pattern plus fine stripes along z (period 2 pi / 40 = 0.157).
fn truth(p: [f64; 3]) -> [f64; 3] {
    [0.5 + 0.25 * (2.0 * p[0] + 1.0).sin(), 0.5 + 0.25 * (3.0 * p[1]).cos(), 0.5 + 0.2 * (40.0 * p[2]).sin()]
}
/// Largest gradient norm of any channel of `truth`.
const TRUTH_GRADIENT: f64 = 8.0;

/// A surface of revolution `r(z)` for z in [z0, z1], `around` x `rows` quads, open at both ends.
fn revolution(r: impl Fn(f64) -> f64, z0: f64, z1: f64, around: u32, rows: u32) -> Mesh {
    let mut p = Vec::new();
    for j in 0..=rows {
        let z = z0 + (z1 - z0) * j as f64 / rows as f64;
        for i in 0..around {
            let a = std::f64::consts::TAU * i as f64 / around as f64;
            p.push([r(z) * a.cos(), r(z) * a.sin(), z]);
        }
    }
    let id = |i: u32, j: u32| j * around + i % around;
    let mut f = Vec::new();
    for j in 0..rows {
        for i in 0..around {
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (p, f)
}

/// A closed UV sphere: the revolution of a circle with pole vertices (and faces there collapsed
/// onto the poles: zero-area triangles included on purpose).
fn sphere(around: u32, rows: u32) -> Mesh {
    let mut p = Vec::new();
    for j in 0..=rows {
        let t = std::f64::consts::PI * j as f64 / rows as f64;
        for i in 0..around {
            let a = std::f64::consts::TAU * i as f64 / around as f64;
            p.push([t.sin() * a.cos(), t.sin() * a.sin(), -t.cos()]);
        }
    }
    let id = |i: u32, j: u32| j * around + i % around;
    let mut f = Vec::new();
    for j in 0..rows {
        for i in 0..around {
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (p, f)
}

fn vase(around: u32, rows: u32) -> Mesh {
    revolution(|z| 0.45 + 0.2 * (2.2 * z).sin() + 0.05 * (9.0 * z).cos(), 0.0, 1.8, around, rows)
}

/// The sphere with three round holes cut out.
fn holed_sphere() -> Mesh {
    let (p, f) = sphere(96, 48);
    let centres = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [-0.6, -0.6, -0.5]];
    let f = f
        .into_iter()
        .filter(|t| {
            let c = (0..3).map(|k| t.iter().map(|&v| p[v as usize][k]).sum::<f64>() / 3.0).collect::<Vec<_>>();
            centres.iter().all(|h| ((c[0] - h[0]).powi(2) + (c[1] - h[1]).powi(2) + (c[2] - h[2]).powi(2)).sqrt() > 0.3)
        })
        .collect();
    (p, f)
}

/// A vase with a fin on a non-manifold edge (three faces on it), a patch whose vertices are
/// duplicated (same positions, new indices), a zero-area face and a face with a repeated index.
fn non_manifold() -> Mesh {
    let (mut p, mut f) = vase(64, 32);
    let (a, b) = (f[100][0], f[100][1]);
    let (pa, pb) = (p[a as usize], p[b as usize]);
    let tip = [(pa[0] + pb[0]) * 0.8, (pa[1] + pb[1]) * 0.8, (pa[2] + pb[2]) / 2.0 + 0.01];
    p.push(tip);
    f.push([a, b, p.len() as u32 - 1]);
    for t in f.iter_mut().skip(1000).take(60) {
        for v in t.iter_mut() {
            p.push(p[*v as usize]);
            *v = p.len() as u32 - 1;
        }
    }
    let (u, v) = (f[1500][0], f[1500][1]);
    let mid = [
        (p[u as usize][0] + p[v as usize][0]) / 2.0,
        (p[u as usize][1] + p[v as usize][1]) / 2.0,
        (p[u as usize][2] + p[v as usize][2]) / 2.0,
    ];
    p.push(mid);
    f.push([u, v, p.len() as u32 - 1]);
    f.push([u, u, v]);
    (p, f)
}

fn colour_truth(points: &[[f64; 3]], _normals: &[[f32; 3]]) -> photofuse::Result<(Vec<[f32; 3]>, Vec<bool>)> {
    Ok((points.iter().map(|&p| truth(p).map(|v| v as f32)).collect(), vec![true; points.len()]))
}

fn build(mesh: &Mesh, params: &TextureParams) -> (TexturedMesh, TextureStats) {
    let mut colour = colour_truth;
    texture::build(&mesh.0, &mesh.1, &[], params, &mut colour).unwrap()
}

fn texel(params_texel: f64) -> TextureParams {
    TextureParams { texel_size: Some(params_texel), ..TextureParams::default() }
}

fn pixel(m: &TexturedMesh, atlas: usize, x: usize, y: usize) -> [f64; 3] {
    let a = &m.atlases[atlas];
    let i = (y * a.width as usize + x) * 3;
    match &a.pixels {
        AtlasPixels::Rgb8(p) => [p[i] as f64 / 255.0, p[i + 1] as f64 / 255.0, p[i + 2] as f64 / 255.0],
        AtlasPixels::Rgb16(p) => [p[i] as f64 / 65535.0, p[i + 1] as f64 / 65535.0, p[i + 2] as f64 / 65535.0],
    }
}

/// Bilinear lookup at (u, v) (v down), texel centres at (x + 0.5) / width, clamped at the edges.
fn bilinear(m: &TexturedMesh, atlas: usize, uv: [f64; 2]) -> [f64; 3] {
    let a = &m.atlases[atlas];
    let (w, h) = (a.width as f64, a.height as f64);
    let (x, y) = (uv[0] * w - 0.5, uv[1] * h - 0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let clamp = |v: f64, n: f64| v.clamp(0.0, n - 1.0) as usize;
    let mut out = [0.0; 3];
    for (dx, dy, wt) in [
        (0.0, 0.0, (1.0 - fx) * (1.0 - fy)),
        (1.0, 0.0, fx * (1.0 - fy)),
        (0.0, 1.0, (1.0 - fx) * fy),
        (1.0, 1.0, fx * fy),
    ] {
        let c = pixel(m, atlas, clamp(x0 + dx, w), clamp(y0 + dy, h));
        for k in 0..3 {
            out[k] += wt * c[k];
        }
    }
    out
}

fn area3(t: [[f64; 3]; 3]) -> f64 {
    let (e1, e2) = (
        [t[1][0] - t[0][0], t[1][1] - t[0][1], t[1][2] - t[0][2]],
        [t[2][0] - t[0][0], t[2][1] - t[0][1], t[2][2] - t[0][2]],
    );
    let c = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
    (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt() / 2.0
}

/// Everything the atlas must hold for any mesh: UVs inside, no two faces covering one texel
/// centre, area distortion within the cone's bound, the colour read back within the error bound,
/// and no background texel anywhere. Returns (max, mean) colour error.
fn check(mesh: &Mesh, m: &TexturedMesh, s: &TextureStats, params: &TextureParams, seed: u64) -> (f64, f64) {
    m.validate().unwrap();
    assert_eq!(m.faces, mesh.1);
    assert_eq!(s.atlas_count(), m.atlases.len());
    let t = s.texel_size;
    let cos_cone = params.max_cone_deg.to_radians().cos();
    // Stretch bound: planar projection in a cone stretches by at most 1 / cos(cone).
    assert!(s.worst_stretch >= 1.0 && s.worst_stretch <= 1.0 / cos_cone + 1e-3, "worst stretch {}", s.worst_stretch);
    assert!(s.fill_ratio > 0.1 && s.fill_ratio <= 1.0, "fill ratio {}", s.fill_ratio);
    for a in &m.atlases {
        assert!(a.width.is_power_of_two() && a.height.is_power_of_two() && a.width <= params.max_texture_size);
    }
    // UVs inside the atlas; area ratio of each face in [cos cone, 1] texel^2 per t^2.
    let mut faces_per_atlas: Vec<Vec<usize>> = vec![Vec::new(); m.atlases.len()];
    for (f, tri) in m.faces.iter().enumerate() {
        let a = m.face_atlas[f] as usize;
        let (w, h) = (m.atlases[a].width as f64, m.atlases[a].height as f64);
        let uv = m.face_uvs[f];
        assert!(uv.iter().flatten().all(|&c| (0.0..=1.0).contains(&c)), "face {f} UVs {uv:?}");
        let q = uv.map(|c| [c[0] as f64 * w, c[1] as f64 * h]);
        let uv_area =
            ((q[1][0] - q[0][0]) * (q[2][1] - q[0][1]) - (q[1][1] - q[0][1]) * (q[2][0] - q[0][0])).abs() / 2.0;
        let a3 = area3(tri.map(|v| mesh.0[v as usize]));
        if a3 > t * t {
            let ratio = uv_area * t * t / a3;
            assert!(ratio > cos_cone * 0.999 && ratio < 1.001, "face {f}: area ratio {ratio}");
        }
        faces_per_atlas[a].push(f);
    }
    // No overlap: rasterise every face at texel centres, strictly inside.
    for (a, fs) in faces_per_atlas.iter().enumerate() {
        let (w, h) = (m.atlases[a].width as usize, m.atlases[a].height as usize);
        let mut owner = vec![u32::MAX; w * h];
        for &f in fs {
            let q = m.face_uvs[f].map(|c| [c[0] as f64 * w as f64, c[1] as f64 * h as f64]);
            let area = (q[1][0] - q[0][0]) * (q[2][1] - q[0][1]) - (q[1][1] - q[0][1]) * (q[2][0] - q[0][0]);
            if area.abs() < 1e-9 {
                continue;
            }
            let lo = |k: usize| q.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min).floor().max(0.0) as usize;
            let hi =
                |k: usize, n: usize| (q.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max).ceil() as usize).min(n);
            for y in lo(1)..hi(1, h) {
                for x in lo(0)..hi(0, w) {
                    let c = [x as f64 + 0.5, y as f64 + 0.5];
                    let e = |a: [f64; 2], b: [f64; 2]| {
                        ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])) / area
                    };
                    if e(q[1], q[2]) > 1e-3 && e(q[2], q[0]) > 1e-3 && e(q[0], q[1]) > 1e-3 {
                        assert_eq!(
                            owner[y * w + x],
                            u32::MAX,
                            "atlas {a} texel ({x}, {y}) in faces {} and {f}",
                            owner[y * w + x]
                        );
                        owner[y * w + x] = f as u32;
                    }
                }
            }
        }
    }
    // Colour read back at random surface points.
    let mut rng = Rng(seed);
    let (mut max_err, mut sum_err, mut n) = (0f64, 0f64, 0usize);
    for _ in 0..20_000 {
        let f = ((rng.next() * m.faces.len() as f64) as usize).min(m.faces.len() - 1);
        let tri = m.faces[f].map(|v| mesh.0[v as usize]);
        if area3(tri) < 1e-9 {
            continue;
        }
        let (mut r1, mut r2) = (rng.next(), rng.next());
        if r1 + r2 > 1.0 {
            (r1, r2) = (1.0 - r1, 1.0 - r2);
        }
        let w = [1.0 - r1 - r2, r1, r2];
        let p = [0, 1, 2].map(|k| w[0] * tri[0][k] + w[1] * tri[1][k] + w[2] * tri[2][k]);
        let uv = [0, 1].map(|k| {
            w[0] * m.face_uvs[f][0][k] as f64 + w[1] * m.face_uvs[f][1][k] as f64 + w[2] * m.face_uvs[f][2][k] as f64
        });
        let got = bilinear(m, m.face_atlas[f] as usize, uv);
        let want = truth(p);
        let err = (0..3).map(|k| (got[k] - want[k]).abs()).fold(0.0, f64::max);
        max_err = max_err.max(err);
        sum_err += err;
        n += 1;
    }
    let mean = sum_err / n as f64;
    // A texel's colour is the truth at a surface point at most a texel diagonal (times the stretch)
    // from where bilinear weights put it, plus 8-bit rounding.
    let bound = TRUTH_GRADIENT * std::f64::consts::SQRT_2 * t * s.worst_stretch + 1.0 / 255.0;
    assert!(max_err < bound, "max colour error {max_err:.4} over bound {bound:.4}");
    assert!(mean < bound / 4.0, "mean colour error {mean:.4} (bound {bound:.4})");
    // No background anywhere: every texel holds an average of truth colours (all channels >= 0.25).
    for (k, a) in m.atlases.iter().enumerate() {
        for y in 0..a.height as usize {
            for x in 0..a.width as usize {
                let c = pixel(m, k, x, y);
                assert!(c.iter().all(|&v| v > 0.24), "atlas {k} texel ({x}, {y}) = {c:?}");
            }
        }
    }
    (max_err, mean)
}

#[test]
fn sphere_vase_holes_non_manifold_and_coarse_meshes_read_back_the_analytic_colour() {
    let cases: Vec<(&str, Mesh, f64)> = vec![
        ("sphere", sphere(128, 64), 0.004),
        ("open vase", vase(128, 64), 0.003),
        ("holed sphere", holed_sphere(), 0.004),
        ("non-manifold", non_manifold(), 0.004),
        ("coarse vase", vase(48, 40), 0.003),
    ];
    for (i, (name, mesh, t)) in cases.iter().enumerate() {
        let params = texel(*t);
        let (m, s) = build(mesh, &params);
        let (max_err, mean) = check(mesh, &m, &s, &params, 17 + i as u64);
        eprintln!(
            "{name}: {} faces, {} charts, {} atlas(es) {:?}, fill {:.3}, worst stretch {:.3}, colour error max {max_err:.4} mean {mean:.4}",
            mesh.1.len(),
            s.chart_count,
            s.atlas_count(),
            s.atlas_sizes,
            s.fill_ratio,
            s.worst_stretch
        );
        if *name == "non-manifold" {
            assert!(s.non_manifold_edges >= 1 && s.degenerate_faces >= 2, "{s:?}");
        }
        if *name == "holed sphere" || *name == "open vase" {
            assert!(s.border_edges > 0);
        }
    }
}

#[test]
fn same_bytes_at_one_and_four_threads() {
    let mesh = non_manifold();
    let params = TextureParams { batch_texels: 50_000, ..texel(0.006) };
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| build(&mesh, &params))
    };
    let (a, sa) = run(1);
    let (b, sb) = run(4);
    assert_eq!(a, b);
    assert_eq!(sa, sb);
}

#[test]
fn unseen_texels_are_filled_from_their_chart_and_counted() {
    let mesh = vase(96, 48);
    // Photos see only the upper part (z > 0.6).
    let mut colour = |p: &[[f64; 3]], _: &[[f32; 3]]| -> photofuse::Result<(Vec<[f32; 3]>, Vec<bool>)> {
        Ok((p.iter().map(|&q| truth(q).map(|v| v as f32)).collect(), p.iter().map(|q| q[2] > 0.6).collect()))
    };
    let params = texel(0.005);
    let (m, s) = texture::build(&mesh.0, &mesh.1, &[], &params, &mut colour).unwrap();
    assert!(s.unseen_texels > 0 && s.unseen_filled_from_chart > 0, "{s:?}");
    assert!(s.unseen_filled_from_chart <= s.unseen_texels);
    // Unseen areas hold colours of the model (no black): every texel's channels stay in range.
    for (k, a) in m.atlases.iter().enumerate() {
        for y in 0..a.height as usize {
            for x in 0..a.width as usize {
                assert!(pixel(&m, k, x, y).iter().all(|&v| v > 0.24));
            }
        }
    }
}

#[test]
fn batches_are_bounded_and_16_bit_atlases_match_8_bit_ones() {
    let mesh = sphere(64, 32);
    let mut largest = 0;
    let mut calls = 0;
    let mut colour = |p: &[[f64; 3]], n: &[[f32; 3]]| {
        largest = largest.max(p.len());
        calls += 1;
        // The normals are unit and point outward on a sphere.
        for (q, n) in p.iter().zip(n) {
            let d = q[0] * n[0] as f64 + q[1] * n[1] as f64 + q[2] * n[2] as f64;
            assert!(d > 0.9, "normal {n:?} at {q:?}");
        }
        colour_truth(p, n)
    };
    let params = TextureParams { batch_texels: 20_000, depth16: true, ..texel(0.004) };
    let (m16, s16) = texture::build(&mesh.0, &mesh.1, &[], &params, &mut colour).unwrap();
    assert!(largest <= 20_000 && calls > 5 && s16.colour_batches == calls, "{largest} {calls}");
    check(&mesh, &m16, &s16, &params, 5);
    let (m8, _) = build(&mesh, &TextureParams { depth16: false, ..params.clone() });
    for (a, b) in m16.atlases.iter().zip(&m8.atlases) {
        let (AtlasPixels::Rgb16(p16), AtlasPixels::Rgb8(p8)) = (&a.pixels, &b.pixels) else { panic!("pixel types") };
        assert!(
            p16.iter().zip(p8).all(|(&x, &y)| ((x as f64 / 65535.0) - (y as f64 / 255.0)).abs() <= 0.5 / 255.0 + 1e-6)
        );
    }
}

#[test]
fn a_small_max_texture_size_spreads_charts_over_several_atlases() {
    let mesh = vase(64, 32);
    let params = TextureParams { max_texture_size: 256, ..texel(0.004) };
    let (m, s) = build(&mesh, &params);
    assert!(s.atlas_count() > 1, "{:?}", s.atlas_sizes);
    assert!(s.atlas_sizes.iter().all(|&(w, h)| w <= 256 && h <= 256));
    check(&mesh, &m, &s, &params, 9);
}

#[test]
fn the_default_texel_size_is_the_finest_photo_footprint_and_a_budget_raises_it() {
    let mesh = sphere(96, 48);
    // Eight cameras on a ring at distance 4 from the centre, focal 1000 px.
    let cameras: Vec<Camera> = (0..8)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 8.0;
            let pose = Pose::look_at([4.0 * a.cos(), 4.0 * a.sin(), 0.3], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
            Camera::new(format!("c{i}"), 1200, 1200, Intrinsics::centred(1000.0, 1200, 1200), Distortion::None, pose)
                .unwrap()
        })
        .collect();
    let mut colour = colour_truth;
    let (_, s) = texture::build(&mesh.0, &mesh.1, &cameras, &TextureParams::default(), &mut colour).unwrap();
    // The nearest surface is 3 units from a camera: footprint 3 / 1000; a low percentile lies
    // just above it.
    let f = s.footprint.unwrap();
    assert!((3.0 / 1000.0 * 0.999..3.3 / 1000.0).contains(&f), "footprint {f}");
    assert_eq!(s.texel_size, f);
    // A budget below what that needs raises the texel size and is kept.
    let budget = s.chart_texels / 4;
    let params = TextureParams { max_texels: Some(budget), ..TextureParams::default() };
    let (m, s2) = texture::build(&mesh.0, &mesh.1, &cameras, &params, &mut colour).unwrap();
    assert!(s2.chart_texels <= budget && s2.texel_size > 1.8 * f, "{} texels at {}", s2.chart_texels, s2.texel_size);
    check(&mesh, &m, &s2, &params, 3);
    // No camera sees it (all behind): refused, naming the texel size.
    let away: Vec<Camera> = cameras
        .iter()
        .map(|c| {
            let centre = c.camera_from_world.centre();
            let pose = Pose::look_at(centre, [centre[0] * 2.0, centre[1] * 2.0, centre[2] * 2.0], [0.0, 0.0, 1.0]);
            Camera { camera_from_world: pose, ..c.clone() }
        })
        .collect();
    let e = texture::build(&mesh.0, &mesh.1, &away, &TextureParams::default(), &mut colour).unwrap_err().to_string();
    assert!(e.contains("texel_size") && e.contains("no camera sees"), "{e}");
}

#[test]
fn bad_input_is_refused_with_the_figure_and_the_reason() {
    let (p, f) = sphere(16, 8);
    let mut colour = colour_truth;
    let err = |p: &[[f64; 3]], f: &[[u32; 3]], params: &TextureParams, colour: &mut texture::ColourFn<'_>| {
        texture::build(p, f, &[], params, colour).unwrap_err().to_string()
    };
    let e = err(&p, &[], &texel(0.01), &mut colour);
    assert!(e.contains("no faces"), "{e}");
    for size in [1000, 32, 0] {
        let e = err(&p, &f, &TextureParams { max_texture_size: size, ..texel(0.01) }, &mut colour);
        assert!(e.contains("max_texture_size") && e.contains(&size.to_string()) && e.contains("power of two"), "{e}");
    }
    let e = err(&p, &f, &TextureParams { max_texels: Some(10), ..texel(0.01) }, &mut colour);
    assert!(e.contains("max_texels") && e.contains("10 texels") && e.contains(&f.len().to_string()), "{e}");
    let e = err(&p, &f, &texel(-1.0), &mut colour);
    assert!(e.contains("texel_size") && e.contains("-1"), "{e}");
    let mut bad = p.clone();
    bad[f[3][1] as usize][0] = f64::NAN;
    let e = err(&bad, &f, &texel(0.01), &mut colour);
    assert!(e.contains(&format!("point {}", f[3][1])), "{e}");
    let e = err(&p, &[[0, 1, 999]], &texel(0.01), &mut colour);
    assert!(e.contains("face 0") && e.contains("999"), "{e}");
    // One face larger than the largest atlas at this texel size.
    let e = err(&p, &f, &TextureParams { max_texture_size: 64, ..texel(0.001) }, &mut colour);
    assert!(e.contains("alone needs") && e.contains("64"), "{e}");
    // A colour function that answers the wrong count, or sees nothing.
    let mut short = |q: &[[f64; 3]], _: &[[f32; 3]]| -> photofuse::Result<(Vec<[f32; 3]>, Vec<bool>)> {
        Ok((vec![[0.5f32; 3]; q.len() - 1], vec![true; q.len()]))
    };
    let e = err(&p, &f, &texel(0.01), &mut short);
    assert!(e.contains("colours") && e.contains("texels"), "{e}");
    let mut blind = |q: &[[f64; 3]], _: &[[f32; 3]]| -> photofuse::Result<(Vec<[f32; 3]>, Vec<bool>)> {
        Ok((vec![[0.0f32; 3]; q.len()], vec![false; q.len()]))
    };
    let e = err(&p, &f, &texel(0.01), &mut blind);
    assert!(e.contains("no texel was seen"), "{e}");
    // Only degenerate faces: still an atlas (one collapsed chart), never a panic.
    let flat = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
    let (m, s) = texture::build(&flat, &[[0, 1, 2], [0, 0, 1]], &[], &texel(0.01), &mut colour).unwrap();
    assert_eq!((s.chart_count, s.degenerate_faces), (1, 2));
    m.validate().unwrap();
}

/// A vase with seeded slivers (a face split into three about a point just off one edge, the
/// sliver's height from 1e-4 down to 1e-10 of that edge, far below what an `f32` UV in a large
/// atlas can hold), zero-area faces of three kinds (a repeated index, a corner duplicated at
/// the same position under a new index, a corner on the midpoint of the opposite edge) and a
/// patch of duplicated vertices. Returns the mesh and the number of zero-area faces added.
fn slivered_vase(seed: u64) -> (Mesh, usize) {
    let (mut p, mut f) = vase(96, 48);
    let mut rng = Rng(seed);
    let n = f.len();
    let mut slivers = 0;
    for _ in 0..40 {
        let k = (rng.next() * n as f64) as usize;
        let [a, b, c] = f[k];
        let (pa, pb, pc) = (p[a as usize], p[b as usize], p[c as usize]);
        let mid = [0, 1, 2].map(|d| (pa[d] + pb[d]) / 2.0);
        // The height off edge ab, towards c, as a fraction of the distance from the midpoint to c.
        let h = 10f64.powf(-4.0 - 6.0 * rng.next());
        let m = [0, 1, 2].map(|d| mid[d] + h * (pc[d] - mid[d]));
        p.push(m);
        let mi = p.len() as u32 - 1;
        // abc = amc + mbc + abm (the sliver), edge ab still shared with the neighbour.
        f[k] = [a, mi, c];
        f.push([mi, b, c]);
        f.push([a, b, mi]);
        slivers += 1;
    }
    assert_eq!(slivers, 40);
    // Zero-area faces.
    let [a, b, _] = f[2000];
    p.push(p[a as usize]);
    let dup = p.len() as u32 - 1;
    let (pa, pb) = (p[a as usize], p[b as usize]);
    p.push([0, 1, 2].map(|d| (pa[d] + pb[d]) / 2.0));
    let on_edge = p.len() as u32 - 1;
    f.extend([[a, a, b], [a, b, dup], [a, b, on_edge]]);
    // A patch whose vertices are duplicated (same positions, new indices): it cuts charts.
    for t in f.iter_mut().skip(3000).take(80) {
        for v in t.iter_mut() {
            p.push(p[*v as usize]);
            *v = p.len() as u32 - 1;
        }
    }
    ((p, f), 3)
}

#[test]
fn slivers_keep_the_stretch_bound_and_zero_area_faces_are_counted_apart() {
    let params = texel(0.002);
    let cos_cone = params.max_cone_deg.to_radians().cos();
    let clean = build(&vase(96, 48), &params).1;
    assert_eq!(clean.degenerate_faces, 0);
    let mut worst: Vec<f64> = Vec::new();
    for seed in [3, 11, 29] {
        let (mesh, zero_area) = slivered_vase(seed);
        let (m, s) = build(&mesh, &params);
        m.validate().unwrap();
        assert!(s.atlas_sizes.iter().any(|&(w, h)| w.max(h) >= 1024), "{:?}", s.atlas_sizes);
        assert_eq!(s.degenerate_faces, zero_area, "seed {seed}");
        assert!(
            s.worst_stretch.is_finite() && s.worst_stretch >= 1.0 && s.worst_stretch <= 1.0 / cos_cone + 1e-3,
            "seed {seed}: worst stretch {} (clean {})",
            s.worst_stretch,
            clean.worst_stretch
        );
        // The stored UVs are the layout rounded to f32: within a small fraction of a texel.
        assert!(s.uv_rounding_texels < 0.01, "seed {seed}: {}", s.uv_rounding_texels);
        worst.push(s.worst_stretch);
    }
    eprintln!("worst stretch clean {:.4}, slivered {worst:.4?}", clean.worst_stretch);
}
