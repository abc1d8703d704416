//! No partial output: a write that fails part-way (an error injected through the writer, as a
//! full disk gives it), and an output path that cannot be written, leave the previous file as it
//! was, or no file, with an error that names the path and says so; through the library and
//! through the `photofuse` binary.

use std::io::Write;
use std::path::Path;

use photofuse::io::atomic::write_atomic;
use photofuse::io::ply::{PlyData, read_ply, write_ply, write_ply_to};
use photofuse::synthetic::{RegistrationSceneSpec, registration_scene};
use photofuse::{Error, PointCloud};

mod common;
use common::{photofuse, s};

/// A writer that accepts `left` bytes, then fails as a full disk does.
struct DiskFull<'a, W: Write> {
    inner: &'a mut W,
    left: usize,
}

impl<W: Write> Write for DiskFull<'_, W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.left == 0 {
            return Err(std::io::Error::new(std::io::ErrorKind::StorageFull, "No space left on device (injected)"));
        }
        let n = buf.len().min(self.left);
        self.left -= n;
        self.inner.write(&buf[..n])
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

fn cloud(n: usize, offset: f64) -> PlyData {
    PlyData {
        cloud: PointCloud::from_points((0..n).map(|i| [offset + i as f64, 0.5, -(i as f64)]).collect()),
        ..Default::default()
    }
}

/// The names in `dir`.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn a_write_error_part_way_leaves_the_previous_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scan.ply");
    let previous = cloud(100, 0.0);
    write_ply(&path, &previous).unwrap();
    let before = std::fs::read(&path).unwrap();

    // 200 000 points (2.4 MB) of which the "disk" takes 1 MB.
    let big = cloud(200_000, 7.0);
    let e = write_atomic(&path, |w| write_ply_to(&mut DiskFull { inner: w, left: 1 << 20 }, &big)).unwrap_err();
    assert!(matches!(&e, Error::Io { source, .. } if source.kind() == std::io::ErrorKind::StorageFull), "{e:?}");
    let msg = e.to_string();
    for part in ["scan.ply", "No space left", "nothing was written", "unchanged"] {
        assert!(msg.contains(part), "`{msg}` does not contain `{part}`");
    }
    assert_eq!(std::fs::read(&path).unwrap(), before, "the previous file is intact");
    assert_eq!(read_ply(&path).unwrap(), previous);
    assert_eq!(names(dir.path()), ["scan.ply"], "no temporary file is left");

    // Without a previous file: no file at all.
    let fresh = dir.path().join("fresh.ply");
    let e = write_atomic(&fresh, |w| write_ply_to(&mut DiskFull { inner: w, left: 4096 }, &big)).unwrap_err();
    assert!(e.to_string().contains("fresh.ply") && e.to_string().contains("nothing was written"), "{e}");
    assert!(!fresh.exists());
    assert_eq!(names(dir.path()), ["scan.ply"]);
}

#[test]
fn the_binary_leaves_outputs_it_cannot_write_as_they_were() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (src, tgt) = (d.join("a.ply"), d.join("b.ply"));
    // A small registration scene: enough for `register` to run.
    let scene = registration_scene(&RegistrationSceneSpec {
        seed: 3,
        target_points: 20_000,
        source_points: 2_000,
        ..Default::default()
    });
    let n_source = scene.source.len();
    write_ply(&src, &PlyData { cloud: PointCloud::from_points(scene.source.clone()), ..Default::default() }).unwrap();
    write_ply(&tgt, &PlyData { cloud: PointCloud::from_points(scene.target.clone()), ..Default::default() }).unwrap();

    // An output folder that cannot be written: a file stands where the folder should be.
    let blocker = d.join("not_a_folder");
    std::fs::write(&blocker, b"keep me").unwrap();
    let out = blocker.join("t.json");
    let (ok, _, err) =
        photofuse(&["register", "--quiet", "--source", s(&src), "--target", s(&tgt), "--out-transform", s(&out)]);
    assert!(!ok, "register wrote into a file");
    assert!(err.contains("not_a_folder/t.json") && err.contains("nothing was written"), "{err}");
    assert_eq!(std::fs::read(&blocker).unwrap(), b"keep me");

    // An output path taken by a non-empty folder: the write fails at the rename, after the data;
    // the folder and what it holds are unchanged, and no temporary file is left beside it.
    let taken = d.join("moved.ply");
    std::fs::create_dir(&taken).unwrap();
    std::fs::write(taken.join("inside.txt"), b"still here").unwrap();
    let before = names(d);
    let (ok, _, err) =
        photofuse(&["register", "--quiet", "--source", s(&src), "--target", s(&tgt), "--out", s(&taken)]);
    assert!(!ok, "register replaced a folder");
    assert!(err.contains("moved.ply") && err.contains("unchanged"), "{err}");
    assert_eq!(std::fs::read(taken.join("inside.txt")).unwrap(), b"still here");
    assert_eq!(names(d), before, "no file appeared or went");

    // Two outputs, the second unwritable: neither is written (the check comes before the work),
    // and a previous transform is left as it was.
    let json = d.join("t.json");
    std::fs::write(&json, b"{\"previous\": true}").unwrap();
    let (ok, _, err) = photofuse(&[
        "register",
        "--quiet",
        "--source",
        s(&src),
        "--target",
        s(&tgt),
        "--out-transform",
        s(&json),
        "--out",
        s(&blocker.join("moved.ply")),
    ]);
    assert!(!ok && err.contains("not_a_folder/moved.ply"), "{err}");
    assert_eq!(std::fs::read(&json).unwrap(), b"{\"previous\": true}");

    // And with both writable, both are written (the checks leave nothing behind).
    let moved = d.join("moved2.ply");
    let (ok, _, err) = photofuse(&[
        "register",
        "--quiet",
        "--source",
        s(&src),
        "--target",
        s(&tgt),
        "--out-transform",
        s(&json),
        "--out",
        s(&moved),
    ]);
    assert!(ok, "{err}");
    assert!(std::fs::read_to_string(&json).unwrap().contains("\"scale\""));
    assert_eq!(read_ply(&moved).unwrap().cloud.points.len(), n_source);
    assert!(names(d).iter().all(|n| !n.ends_with(".tmp")), "{:?}", names(d));
}

#[test]
fn files_that_belong_together_are_replaced_together_or_not_at_all() {
    use photofuse::camera::{Camera, CameraSet, Distortion, Intrinsics, Pose};
    use photofuse::io::bundler::write_bundler;
    use photofuse::io::colmap::{ColmapFormat, write_colmap};
    let camera = |name: &str, f: f64| {
        let pose = Pose::look_at([3.0, 1.0, 2.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        Camera::new(name, 640, 480, Intrinsics::centred(f, 640, 480), Distortion::None, pose).unwrap()
    };
    let old = CameraSet { cameras: vec![camera("a.png", 500.0)], points: None };
    let new = CameraSet { cameras: vec![camera("b.png", 700.0), camera("c.png", 710.0)], points: None };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();

    // Bundler: the list cannot be written (a folder is where it goes); the .out stays the old one.
    let (out, list) = (d.join("bundle.out"), d.join("list.txt"));
    write_bundler(&out, &list, &old).unwrap();
    let before = std::fs::read(&out).unwrap();
    let blocked_list = d.join("blocked.list.txt");
    std::fs::create_dir(&blocked_list).unwrap();
    std::fs::write(blocked_list.join("x"), b"x").unwrap();
    let e = write_bundler(&out, &blocked_list, &new).unwrap_err().to_string();
    assert!(e.contains("blocked.list.txt") && e.contains("nothing was written"), "{e}");
    assert_eq!(std::fs::read(&out).unwrap(), before, "bundle.out was not replaced without its list");
    // And a list in a folder that does not exist.
    let e = write_bundler(&out, &d.join("missing/list.txt"), &new).unwrap_err().to_string();
    assert!(e.contains("missing/list.txt") && e.contains("nothing was written"), "{e}");
    assert_eq!(std::fs::read(&out).unwrap(), before);

    // COLMAP: points3D.txt cannot be written; cameras.txt and images.txt stay the old ones.
    let model = d.join("model");
    write_colmap(&model, &old, ColmapFormat::Text).unwrap();
    let old_files: Vec<Vec<u8>> =
        ["cameras.txt", "images.txt"].iter().map(|f| std::fs::read(model.join(f)).unwrap()).collect();
    std::fs::remove_file(model.join("points3D.txt")).unwrap();
    std::fs::create_dir(model.join("points3D.txt")).unwrap();
    std::fs::write(model.join("points3D.txt/x"), b"x").unwrap();
    let e = write_colmap(&model, &new, ColmapFormat::Text).unwrap_err().to_string();
    assert!(e.contains("points3D.txt") && e.contains("nothing was written"), "{e}");
    for (f, bytes) in ["cameras.txt", "images.txt"].iter().zip(&old_files) {
        assert_eq!(&std::fs::read(model.join(f)).unwrap(), bytes, "{f} was replaced alone");
    }
    assert_eq!(names(&model), ["cameras.txt", "images.txt", "points3D.txt"], "no temporary file is left");
}
