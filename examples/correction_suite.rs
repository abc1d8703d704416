//! The correction on 24 random scenes nobody tuned to (`synthetic::suite`), with and without
//! masks: per scene the blend, the corrected result and the exact-camera blend (PSNR of vertex
//! colour against the true albedo, over the points seen), the exact cameras corrected, and the
//! fitted fields' error against the true displacement per photo (median over the photos of each
//! photo's median, the worst photo's median and 95th percentile). Then the figures the issue's
//! targets are about: the gap to the exact blend (median, 90th percentile, worst), scenes below
//! the blend, exact cameras against the blend, warped scenes.
//!
//! `cargo run --release --example correction_suite [seed ...] [--photos]`: no seed runs the
//! suite's 24 (drawn once, from /dev/urandom, and written down here and in BENCHMARKS.md);
//! `--photos` prints every photo's field error and verdicts; `--no-masks` runs only the scenes
//! without masks and `--masks` only those with them (the other columns then read NaN);
//! `--placement stride|texture|moved` places the consensus's anchors so (default: the
//! library's default, [`AnchorPlacement`]); `--common` prints, per scene, the motion common to all
//! photos in the applied fields' errors and in the given cameras' errors
//! ([`common_motion`]: is the correction's gauge at the cameras' average?).
use photofuse::camera::Camera;
use photofuse::correction::{AnchorPlacement, CorrectionMode, CorrectionParams};
use photofuse::fusion::{ColorField, project_colors};
use photofuse::projection::{Photo, ProjectionParams};
use photofuse::synthetic::field_error::{FieldError, common_motion, field_errors};
use photofuse::synthetic::suite::{SuiteScene, SuiteSpec, suite_scene};

/// The suite's seeds, drawn once.
pub const SEEDS: [u64; 24] = [
    8099616, 11955665, 8589609, 11805419, 11465454, 4349209, 3841039, 11457941, 11386106, 995013, 13092804, 6695236,
    334876, 11815624, 7095224, 12860455, 10422477, 9205680, 10186584, 11902234, 6877281, 16664324, 12422439, 7056524,
];

/// `--anchors N`: the consensus's anchor budget (default the library's, 12 000).
static ANCHORS: std::sync::OnceLock<usize> = std::sync::OnceLock::new();

/// `--diag`: per photo, the applied field's signed error.
static DIAG: std::sync::OnceLock<bool> = std::sync::OnceLock::new();

/// The anchor placement `--placement` asked for.
static PLACEMENT: std::sync::OnceLock<AnchorPlacement> = std::sync::OnceLock::new();
/// Whether `--common` asked for the common motion.
static COMMON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();

fn colour(scene: &SuiteScene, photos: &[Photo], mode: CorrectionMode) -> ColorField {
    let anchor_placement = PLACEMENT.get().copied().unwrap_or_default();
    let params = ProjectionParams {
        exposure_iterations: 3,
        correction: CorrectionParams {
            mode,
            anchor_placement,
            max_anchors: ANCHORS.get().copied().unwrap_or(12_000),
            ..Default::default()
        },
        ..Default::default()
    };
    project_colors(&scene.points, &scene.normals, Some(&scene.faces), photos, &params).expect("projection")
}

fn psnr(scene: &SuiteScene, f: &ColorField) -> f64 {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for ((c, a), &k) in f.colors.iter().zip(&scene.albedo).zip(&f.n_photos) {
        if k > 0 {
            sum += (0..3).map(|ch| ((c[ch] - a[ch]) as f64).powi(2)).sum::<f64>();
            n += 3;
        }
    }
    10.0 * (sum / n.max(1) as f64).recip().log10()
}

fn unmasked(photos: &[Photo]) -> Vec<Photo> {
    photos.iter().map(Photo::without_mask).collect()
}

fn fields(scene: &SuiteScene, f: &ColorField, label: &str, print: bool) -> Vec<FieldError> {
    let exact: Vec<Camera> = scene.photos.iter().map(|p| p.camera.clone()).collect();
    let photos = &f.correction.as_ref().expect("a correction summary").photos;
    let tol = 0.0075 * bounds_diagonal(&scene.points);
    let e = field_errors((&scene.points, &scene.faces), &exact, &scene.given, &scene.warps, photos, tol, 2);
    if print {
        for (k, (fe, p)) in e.iter().zip(photos).enumerate() {
            println!(
                "  {label} photo {k:2}: field error {:.2} / {:.2} px (truth {:.2} / {:.2}, {} pts) field {} local {} \
                 saturated {}/{} matches {} silhouette {}",
                fe.median_px,
                fe.p95_px,
                fe.truth_median_px,
                fe.truth_p95_px,
                fe.points,
                p.accepted,
                p.local_accepted,
                p.saturated,
                p.attempted,
                p.matches,
                p.silhouette_used
            );
        }
    }
    if COMMON.get().copied().unwrap_or(false) {
        let m = common_motion((&scene.points, &scene.faces), &exact, &scene.given, &scene.warps, photos, tol, 4);
        println!(
            "  {label} common motion ({} samples): error rms {:.2} px, its similarity {:.2} px (scale {:+.3} %), \
             affine {:.2} px; truth rms {:.2} px, its similarity {:.2} px (scale {:+.3} %), affine {:.2} px; \
             error + truth's common: similarity {:.2} px, affine {:.2} px; without the scale: error {:.2}, truth {:.2} px; \
             parametric fields alone: similarity {:.2} px, + truth's {:.2} px",
            m.samples,
            m.error_rms_px,
            m.error_common_px,
            100.0 * m.error_scale,
            m.error_affine_px,
            m.truth_rms_px,
            m.truth_common_px,
            100.0 * m.truth_scale,
            m.truth_affine_px,
            m.from_average_px,
            m.from_average_affine_px,
            m.error_rigid_px,
            m.truth_rigid_px,
            m.parametric_common_px,
            m.parametric_from_average_px
        );
    }
    e
}

/// What any fit could reach: the correction's re-blend (its photos, gains and best few photos
/// per point) with each photo's field replaced by the truth (an 8-parameter field fitted to the
/// true displacement at the points the photo sees, plus a local grid on what it leaves), and
/// the same with the exact blend's gains. Also the exact blend of only each point's best
/// `per_point` photos (what the re-blend keeps). Returns (truth fields, truth fields with the
/// exact gains, exact best-k blend, truth fit's median error px).
fn bound(scene: &SuiteScene, photos: &[Photo], corrected: &ColorField, exact: &ColorField) -> (f64, f64, f64, f64) {
    use photofuse::correction::local_field::{LocalField, ResidualSample};
    use photofuse::correction::photo_field::{FieldEquation, fit_fields};
    use photofuse::fusion::{FittedColouring, PhotoSource, SurfaceSamples, colour_points_with_fit};
    use photofuse::projection::DepthBuffer;
    use photofuse::projection::visibility::visible;
    let summary = corrected.correction.as_ref().expect("a correction summary");
    let diag = bounds_diagonal(&scene.points);
    let tol = 0.0075 * diag;
    let block = (2 * summary.sizes.half_block + 1) as f64;
    let mut truth_photos = summary.photos.clone();
    let mut errs = Vec::new();
    for (k, pc) in truth_photos.iter_mut().enumerate() {
        let (ex, gv) = (&scene.photos[k].camera, &scene.given[k]);
        let depth = DepthBuffer::rasterise_mesh(ex, &scene.points, &scene.faces);
        let size = [ex.width as f64, ex.height as f64];
        let inside = |u: [f64; 2]| u[0] >= 0.0 && u[1] >= 0.0 && u[0] < size[0] && u[1] < size[1];
        let warp = scene.warps.get(k).and_then(|w| w.as_ref());
        let mut samples = Vec::new();
        for p in &scene.points {
            let Some((v, _)) = visible(ex, &depth, *p, tol) else { continue };
            let Some(u) = gv.project(*p) else { continue };
            let shown = photofuse::synthetic::field_error::shown_at(v, warp, size);
            if inside(u) && inside(shown) {
                samples.push((u, [shown[0] - u[0], shown[1] - u[1]]));
            }
        }
        let mut field = photofuse::correction::PhotoField::zero(gv.width, gv.height);
        let mut eqs = Vec::new();
        for &(u, t) in &samples {
            let b = field.basis(u);
            eqs.push(FieldEquation::silhouette(0, &b, [1.0, 0.0], t[0]));
            eqs.push(FieldEquation::silhouette(0, &b, [0.0, 1.0], t[1]));
        }
        let (fitted, _) = fit_fields(1, &eqs, &[], &[], 1e9, 1, 1e-12);
        field.params = fitted[0];
        let residual: Vec<ResidualSample> = samples
            .iter()
            .map(|&(u, t)| {
                let e = field.eval(u);
                ResidualSample { pixel: u, residual: [t[0] - e[0], t[1] - e[1]], weight: 1.0, normal: None }
            })
            .collect();
        let local = LocalField::fit(&residual, block).unwrap_or_else(LocalField::zero);
        if DIAG.get().copied().unwrap_or(false) && samples.len() >= 200 {
            // The correction's own applied field against the truth: signed mean, and the
            // medians of |error| with the local grid, without it, and about the mean.
            let (f0, l0) = (&pc.field, &pc.local);
            let err_of = |u: [f64; 2], t: [f64; 2], with_local: bool| {
                let a = f0.eval(u);
                let b = if with_local { l0.eval(u) } else { [0.0; 2] };
                [a[0] + b[0] - t[0], a[1] + b[1] - t[1]]
            };
            let n = samples.len() as f64;
            let mean = samples.iter().fold([0.0; 2], |m, &(u, t)| {
                let e = err_of(u, t, true);
                [m[0] + e[0] / n, m[1] + e[1] / n]
            });
            let med = |f: &dyn Fn([f64; 2], [f64; 2]) -> f64| {
                let mut v: Vec<f64> = samples.iter().map(|&(u, t)| f(u, t)).collect();
                v.sort_unstable_by(f64::total_cmp);
                v[v.len() / 2]
            };
            let with = med(&|u, t| {
                let e = err_of(u, t, true);
                e[0].hypot(e[1])
            });
            let without = med(&|u, t| {
                let e = err_of(u, t, false);
                e[0].hypot(e[1])
            });
            let centred = med(&|u, t| {
                let e = err_of(u, t, true);
                (e[0] - mean[0]).hypot(e[1] - mean[1])
            });
            println!(
                "    photo {k:2}: mean error ({:+.3}, {:+.3}) px, median |e| {with:.3} (no local {without:.3}, about the mean {centred:.3}) local {} matches {} sil {}",
                mean[0], mean[1], pc.local_accepted, pc.matches, pc.silhouette_used
            );
        }
        let mut e: Vec<f64> = samples
            .iter()
            .map(|&(u, t)| {
                let (a, b) = (field.eval(u), local.eval(u));
                (a[0] + b[0] - t[0]).hypot(a[1] + b[1] - t[1])
            })
            .collect();
        e.sort_unstable_by(f64::total_cmp);
        if !e.is_empty() {
            errs.push(e[e.len() / 2]);
        }
        pc.field = field;
        pc.local = local;
        pc.search_px = 1e6;
        pc.wrong_pose = false;
    }
    errs.sort_unstable_by(f64::total_cmp);
    let cameras: Vec<Camera> = photos.iter().map(|p| p.camera.clone()).collect();
    let params = ProjectionParams {
        exposure_iterations: 3,
        correction: CorrectionParams { mode: CorrectionMode::Consensus, ..Default::default() },
        ..Default::default()
    };
    let load = |k: usize| Ok(photos[k].clone());
    let depth = |k: usize| Ok(DepthBuffer::rasterise_mesh(&cameras[k], &scene.points, &scene.faces));
    let source = PhotoSource {
        cameras: &cameras,
        load: &load,
        depth: &depth,
        tolerance: params.depth_tolerance * diag,
        progress: None,
    };
    let samples = SurfaceSamples { points: &scene.points, normals: &scene.normals };
    let run = |gains: &[f32]| {
        let fit = FittedColouring {
            gains: gains.to_vec(),
            photos: truth_photos.clone(),
            sizes: Some(summary.sizes),
            excluded: vec![false; photos.len()],
        };
        psnr(scene, &colour_points_with_fit(samples, &source, &fit, &params).expect("fitted colouring"))
    };
    let with_gains = run(&corrected.photo_gains);
    let exact_gains = run(&exact.photo_gains);
    let best = ProjectionParams { exposure_iterations: 3, best_k: params.correction.per_point(), ..Default::default() };
    let best_k = psnr(
        scene,
        &project_colors(&scene.points, &scene.normals, Some(&scene.faces), &scene.photos, &best).expect("projection"),
    );
    (with_gains, exact_gains, best_k, errs.get(errs.len() / 2).copied().unwrap_or(f64::NAN))
}

/// `--silhouettes`: with the exact cameras, each photo's silhouette samples' mean offset on
/// each side of the outline (normal within 45 degrees of +x, -x, +y, -y) and overall: what a
/// perfect camera still reads.
fn silhouette_bias(scene: &SuiteScene) {
    use photofuse::correction::silhouette::{open_border_band, silhouette_samples};
    use photofuse::projection::DepthBuffer;
    let edges = photofuse::projection::mesh::boundary_edges(&scene.faces);
    for (k, p) in scene.photos.iter().enumerate() {
        let Some(mask) = &p.image.mask else { continue };
        let depth = DepthBuffer::rasterise_mesh(&p.camera, &scene.points, &scene.faces);
        let band = (!edges.is_empty()).then(|| open_border_band(&p.camera, &scene.points, &edges, 4.0));
        let sil = silhouette_samples(&depth, mask, 18.0, 4000, band.as_deref());
        let mut sides = [(0.0f64, 0usize); 4];
        let mut all = (0.0f64, 0usize);
        for smp in &sil.samples {
            let (nx, ny) = (smp.normal[0] as f64, smp.normal[1] as f64);
            let side = if nx.abs() >= ny.abs() {
                if nx > 0.0 { 0 } else { 1 }
            } else if ny > 0.0 {
                2
            } else {
                3
            };
            sides[side].0 += smp.offset as f64;
            sides[side].1 += 1;
            all.0 += smp.offset as f64;
            all.1 += 1;
        }
        let m = |(s, n): (f64, usize)| if n > 0 { format!("{:+.3} ({n})", s / n as f64) } else { "-".into() };
        println!(
            "    exact photo {k:2}: silhouette mean offset +x {} -x {} +y {} -y {} all {}",
            m(sides[0]),
            m(sides[1]),
            m(sides[2]),
            m(sides[3]),
            m(all)
        );
    }
}

fn bounds_diagonal(points: &[[f64; 3]]) -> f64 {
    photofuse::cloud::bounds_of(points).map_or(1.0, |b| b.diagonal())
}

/// (median over photos of the photo medians, worst photo median, worst photo p95), pixels,
/// over the photos that see at least 200 points.
fn field_summary(e: &[FieldError]) -> (f64, f64, f64) {
    let seen: Vec<&FieldError> = e.iter().filter(|f| f.points >= 200).collect();
    let mut m: Vec<f64> = seen.iter().map(|f| f.median_px).collect();
    m.sort_unstable_by(f64::total_cmp);
    if m.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    (m[m.len() / 2], m[m.len() - 1], seen.iter().map(|f| f.p95_px).fold(0.0, f64::max))
}

struct Row {
    seed: u64,
    warp: bool,
    exact: f64,
    exact_corr: f64,
    blend: f64,
    corr: f64,
    exact_nm: f64,
    blend_nm: f64,
    corr_nm: f64,
    exact_corr_nm: f64,
}

fn quantile(v: &[f64], q: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_unstable_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let print = args.iter().any(|a| a == "--photos");
    COMMON.set(args.iter().any(|a| a == "--common")).expect("set once");
    let only_nm = args.iter().any(|a| a == "--no-masks");
    let only_m = args.iter().any(|a| a == "--masks");
    let with_bound = args.iter().any(|a| a == "--bound") || args.iter().any(|a| a == "--diag");
    DIAG.set(args.iter().any(|a| a == "--diag")).expect("set once");
    if let Some(n) = args.iter().position(|a| a == "--anchors").and_then(|i| args.get(i + 1)?.parse().ok()) {
        ANCHORS.set(n).expect("set once");
    }
    let (run_m, run_nm) = (!only_nm || only_m, !only_m || only_nm);
    if let Some(i) = args.iter().position(|a| a == "--placement") {
        let placement = match args.get(i + 1).map(String::as_str) {
            Some("stride") => AnchorPlacement::Stride,
            Some("texture") => AnchorPlacement::Texture,
            Some("moved") => AnchorPlacement::Moved,
            other => {
                eprintln!("--placement: expected stride, texture or moved, got {other:?}");
                std::process::exit(2);
            }
        };
        PLACEMENT.set(placement).expect("set once");
        println!("anchor placement: {placement:?}");
    }
    let chosen: Vec<u64> = args
        .iter()
        .enumerate()
        .filter(|(i, _)| *i == 0 || args[i - 1] != "--anchors")
        .filter_map(|(_, a)| a.parse().ok())
        .collect();
    let seeds = if chosen.is_empty() { SEEDS.to_vec() } else { chosen };
    println!(
        "| seed | scene | error mean/max px | exact | blend | corrected | exact corrected | field med/worst/p95 px | \
         no masks: exact | blend | corrected | exact corrected | field med/worst/p95 px |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut rows = Vec::new();
    for seed in seeds {
        let t = std::time::Instant::now();
        let scene = suite_scene(&SuiteSpec::draw(seed));
        let given = scene.given_photos();
        if args.iter().any(|a| a == "--silhouettes") {
            silhouette_bias(&scene);
            continue;
        }
        let nan = (f64::NAN, f64::NAN, f64::NAN);
        let (mut exact, mut exact_corr, mut blend, mut corr, mut fm) = (f64::NAN, f64::NAN, f64::NAN, f64::NAN, nan);
        if run_m {
            let exact_field = colour(&scene, &scene.photos, CorrectionMode::Off);
            exact = psnr(&scene, &exact_field);
            let exact_corrected = colour(&scene, &scene.photos, CorrectionMode::Consensus);
            exact_corr = psnr(&scene, &exact_corrected);
            if DIAG.get().copied().unwrap_or(false) {
                // Given the exact cameras the truth is zero: what the fit claims before its
                // check (the 8-parameter field) is the estimator's own error.
                let cams: Vec<Camera> = scene.photos.iter().map(|p| p.camera.clone()).collect();
                let photos = &exact_corrected.correction.as_ref().expect("a correction summary").photos;
                let tol = 0.0075 * bounds_diagonal(&scene.points);
                let unfitted: Vec<_> = photos
                    .iter()
                    .map(|p| {
                        let mut q = p.clone();
                        q.field = p.fitted;
                        q.local = photofuse::correction::local_field::LocalField::zero();
                        q
                    })
                    .collect();
                let e = field_errors((&scene.points, &scene.faces), &cams, &cams, &scene.warps, &unfitted, tol, 2);
                let mut m: Vec<f64> = e.iter().filter(|f| f.points >= 200).map(|f| f.median_px).collect();
                m.sort_unstable_by(f64::total_cmp);
                let accepted = photos.iter().filter(|p| p.accepted).count();
                println!(
                    "  exact cameras {seed}: fitted 8-parameter fields |f| median over photos {:.3} px, worst {:.3} ({accepted} of {} accepted)",
                    m.get(m.len() / 2).copied().unwrap_or(f64::NAN),
                    m.last().copied().unwrap_or(f64::NAN),
                    photos.len()
                );
            }
            blend = psnr(&scene, &colour(&scene, &given, CorrectionMode::Off));
            let c = colour(&scene, &given, CorrectionMode::Consensus);
            corr = psnr(&scene, &c);
            fm = field_summary(&fields(&scene, &c, "masks", print));
            if with_bound {
                let (b, bg, bk, fe) = bound(&scene, &given, &c, &exact_field);
                println!(
                    "  bound {seed} masks: truth fields {b:.2} dB, with the exact gains {bg:.2}; exact best-k blend \
                     {bk:.2}; truth fit error {fe:.3} px (exact {exact:.2}, corrected {corr:.2})"
                );
            }
        }
        let (mut exact_nm, mut blend_nm, mut corr_nm, mut exact_corr_nm, mut fn_) =
            (f64::NAN, f64::NAN, f64::NAN, f64::NAN, nan);
        if run_nm {
            let (ex_nm, gv_nm) = (unmasked(&scene.photos), unmasked(&given));
            exact_nm = psnr(&scene, &colour(&scene, &ex_nm, CorrectionMode::Off));
            exact_corr_nm = psnr(&scene, &colour(&scene, &ex_nm, CorrectionMode::Consensus));
            blend_nm = psnr(&scene, &colour(&scene, &gv_nm, CorrectionMode::Off));
            let c_nm = colour(&scene, &gv_nm, CorrectionMode::Consensus);
            corr_nm = psnr(&scene, &c_nm);
            fn_ = field_summary(&fields(&scene, &c_nm, "no masks", print));
        }
        let (mean, max) = scene.misregistration_px;
        println!(
            "| {seed} | {} | {mean:.1} / {max:.1} | {exact:.2} | {blend:.2} | {corr:.2} | {exact_corr:.2} | \
             {:.2} / {:.2} / {:.2} | {exact_nm:.2} | {blend_nm:.2} | {corr_nm:.2} | {exact_corr_nm:.2} | \
             {:.2} / {:.2} / {:.2} |",
            scene.spec.describe(),
            fm.0,
            fm.1,
            fm.2,
            fn_.0,
            fn_.1,
            fn_.2,
        );
        eprintln!("seed {seed}: {:.1} s", t.elapsed().as_secs_f64());
        rows.push(Row {
            seed,
            warp: scene.spec.warp_px > 0.0,
            exact,
            exact_corr,
            blend,
            corr,
            exact_nm,
            blend_nm,
            corr_nm,
            exact_corr_nm,
        });
    }
    // Gaps to the exact blend (positive: below it); warped scenes have no exact camera.
    let plain: Vec<&Row> = rows.iter().filter(|r| !r.warp).collect();
    let gap: Vec<f64> = plain.iter().map(|r| r.exact - r.corr).collect();
    let gap_nm: Vec<f64> = plain.iter().map(|r| r.exact_nm - r.corr_nm).collect();
    if !gap.is_empty() {
        println!(
            "\nmasks, {} unwarped scenes: gap to the exact blend median {:.2} dB, 90th pct {:.2}, worst {:.2} (seed {})",
            gap.len(),
            quantile(&gap, 0.5),
            quantile(&gap, 0.9),
            quantile(&gap, 1.0),
            plain[gap.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0].seed
        );
        println!(
            "no masks: gap median {:.2} dB, 90th pct {:.2}, worst {:.2}",
            quantile(&gap_nm, 0.5),
            quantile(&gap_nm, 0.9),
            quantile(&gap_nm, 1.0)
        );
    }
    let below: Vec<u64> = rows.iter().filter(|r| r.corr < r.blend || r.corr_nm < r.blend_nm).map(|r| r.seed).collect();
    println!("below the blend (masks or not): {below:?}");
    let exact_dev = rows.iter().filter(|r| !r.warp).map(|r| (r.exact_corr - r.exact).abs()).fold(0.0, f64::max);
    println!("exact cameras corrected vs their blend: largest |difference| {exact_dev:.2} dB");
    let exact_dev_nm =
        rows.iter().filter(|r| !r.warp).map(|r| (r.exact_corr_nm - r.exact_nm).abs()).fold(0.0, f64::max);
    println!("no masks: exact cameras corrected vs their blend: largest |difference| {exact_dev_nm:.2} dB");
    let warped: Vec<f64> = rows.iter().filter(|r| r.warp).map(|r| r.corr).collect();
    if !warped.is_empty() {
        println!("warped scenes corrected (masks): {warped:.2?} dB");
    }
}
