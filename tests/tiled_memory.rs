//! The tiled colouring stays under its memory cap, measured: the peak RSS `photofuse colorize`
//! reports (its own VmHWM) on a scan whose in-memory colouring needs more than the cap.

use photofuse::io::ply::read_ply;
use photofuse::synthetic::textured::{TexturedSceneSpec, textured_scene};
use photofuse::tiling::memory::MemoryBudget;

mod common;
use common::{photofuse, s, write_plain_scene};

/// The peak memory `photofuse colorize` reports (its VmHWM: the child's own, which getrusage of
/// the children cannot give, as it counts this process's memory for a child until its exec).
fn reported_peak(stdout: &str) -> u64 {
    let at = stdout.find("peak memory ").unwrap_or_else(|| panic!("no peak memory in {stdout}")) + 12;
    let rest = &stdout[at..];
    let end = rest.find(')').unwrap();
    photofuse::tiling::memory::parse_bytes(&rest[..end].replace(' ', "")).unwrap()
}

/// The vase of about a million vertices and 4 photos of 640 × 480, written to `dir`.
fn write_scene(dir: &std::path::Path) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf, u64, u64) {
    let scene = textured_scene(&TexturedSceneSpec {
        n_theta: 1024,
        n_z: 1000,
        photos: 4,
        width: 640,
        height: 480,
        supersample: 1,
        ..Default::default()
    });
    let (scan, model, photos) = write_plain_scene(dir, &scene);
    (scan, model, photos, scene.points.len() as u64, scene.faces.len() as u64)
}

#[test]
fn a_scan_larger_than_the_cap_is_coloured_under_it() {
    let dir = tempfile::tempdir().unwrap();
    let (scan, model, photos, n, faces) = write_scene(dir.path());
    let cap: u64 = 160 << 20;
    let budget = MemoryBudget::new(cap);
    let need = budget.in_memory_need(n, faces, 640 * 480, false);
    assert!(need > cap, "the scene must not fit: {need} bytes");
    let run = |out: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "colorize",
            "--quiet",
            "--scan",
            s(&scan),
            "--cameras",
            s(&model),
            "--images",
            s(&photos),
            "--no-correction",
            "--out",
            s(out),
        ];
        args.extend_from_slice(extra);
        let (ok, stdout, stderr) = photofuse(&args);
        assert!(ok, "{stderr}");
        stdout
    };
    let tiled = dir.path().join("tiled.ply");
    let stdout = run(&tiled, &["--max-memory", "160MiB"]);
    let tiled_peak = reported_peak(&stdout);
    // Its 24 MB of positions are more than the planner's room under this cap: the triangles'
    // corners were dereferenced out of core (36 bytes a triangle: the PLY holds floats).
    assert!(stdout.contains("tiled: ") && stdout.contains("positions out of core (71 MiB"), "{stdout}");
    if std::env::var_os("PF_KEEP").is_some() {
        eprintln!("scene kept in {}", dir.keep().display());
        return;
    }
    assert!(tiled_peak < cap, "peak RSS {tiled_peak} bytes over the cap {cap}");
    let memory = dir.path().join("memory.ply");
    let memory_peak = reported_peak(&run(&memory, &["--max-memory", "4GiB"]));
    eprintln!("{stdout}peak RSS: tiled {} MiB (cap 160 MiB), in memory {} MiB", tiled_peak >> 20, memory_peak >> 20);
    // The same scan in memory does not fit the cap.
    assert!(memory_peak > cap, "the in-memory run stayed under the cap too: {memory_peak} bytes");
    assert_eq!(read_ply(&tiled).unwrap(), read_ply(&memory).unwrap());
}

/// With the consensus correction: the plan's global fit (on every 6th vertex) and the tile jobs
/// stay under a cap the in-memory correction's estimate is far above, measured.
#[test]
fn the_correction_tiled_stays_under_the_cap() {
    let dir = tempfile::tempdir().unwrap();
    let (scan, model, photos, n, faces) = write_scene(dir.path());
    let cap: u64 = 400 << 20;
    let need = MemoryBudget::new(cap).in_memory_need(n, faces, 640 * 480, true);
    assert!(need > 2 * cap, "the scene must not fit: {need} bytes");
    let out = dir.path().join("tiled.ply");
    let (ok, stdout, stderr) = photofuse(&[
        "colorize",
        "--quiet",
        "--scan",
        s(&scan),
        "--cameras",
        s(&model),
        "--images",
        s(&photos),
        "--max-memory",
        "400MiB",
        "--out",
        s(&out),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("tiled: ") && stdout.contains("fitted once on"), "{stdout}");
    let peak = reported_peak(&stdout);
    eprintln!("{stdout}peak RSS tiled with correction: {} MiB (cap 400 MiB)", peak >> 20);
    assert!(peak < cap, "peak RSS {peak} bytes over the cap {cap}");
    let ply = read_ply(&out).unwrap();
    assert!(ply.scalars.iter().any(|f| f.name == "scalar_displacement_px"));
}

/// A cloud of a million points without normals: the tiled run (PCA normals and splat radii from
/// each tile and its halo) stays under a cap the in-memory run is above, and gives its colours.
/// The points are jittered (seeded): the vase's rings would otherwise tie neighbours exactly.
#[test]
fn a_cloud_larger_than_the_cap_is_coloured_under_it() {
    use photofuse::io::ply::{PlyData, write_ply};
    let dir = tempfile::tempdir().unwrap();
    let (scan, model, photos, n, _) = write_scene(dir.path());
    let mesh = read_ply(&scan).unwrap();
    let mut rng = photofuse::synthetic::Rng::new(23);
    let points: Vec<[f64; 3]> = mesh.cloud.points.iter().map(|p| p.map(|c| c + 1e-4 * (rng.uniform() - 0.5))).collect();
    let cloud = dir.path().join("cloud.ply");
    write_ply(&cloud, &PlyData { cloud: photofuse::PointCloud::from_points(points), ..Default::default() }).unwrap();
    let cap: u64 = 200 << 20;
    assert!(MemoryBudget::new(cap).in_memory_need(n, 0, 640 * 480, false) > cap);
    let run = |out: &std::path::Path, max: &str| {
        let (ok, stdout, stderr) = photofuse(&[
            "colorize",
            "--quiet",
            "--scan",
            s(&cloud),
            "--cameras",
            s(&model),
            "--images",
            s(&photos),
            "--no-correction",
            "--max-memory",
            max,
            "--out",
            s(out),
        ]);
        assert!(ok, "{stderr}");
        stdout
    };
    let tiled = dir.path().join("tiled.ply");
    let stdout = run(&tiled, "200MiB");
    assert!(stdout.contains("tiled: "), "{stdout}");
    let tiled_peak = reported_peak(&stdout);
    let memory = dir.path().join("memory.ply");
    let memory_peak = reported_peak(&run(&memory, "4GiB"));
    eprintln!(
        "{stdout}cloud peak RSS: tiled {} MiB (cap 200 MiB), in memory {} MiB",
        tiled_peak >> 20,
        memory_peak >> 20
    );
    assert!(tiled_peak < cap, "peak RSS {tiled_peak} bytes over the cap {cap}");
    assert!(memory_peak > cap, "the in-memory run stayed under the cap too: {memory_peak} bytes");
    // PCA normals have no sign: with a one-sided angle factor about half the points faced away
    // from every photo (549 085 of 1 024 000 were coloured); two-sided, about as many as the mesh.
    let coloured: u64 = stdout.split("coloured ").nth(1).and_then(|r| r.split(' ').next()?.parse().ok()).unwrap();
    assert!(coloured * 10 > n * 9, "{coloured} of {n} coloured");
    assert_eq!(read_ply(&tiled).unwrap(), read_ply(&memory).unwrap());
}
