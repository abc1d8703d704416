"""CameraSet: reading what the test wrote, projection, moving, writing, the CLI, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import photofuse as pf

from conftest import look_at, make_plane_scene, short_decimals, write_colmap, write_transform_json


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return make_plane_scene(tmp_path_factory.mktemp("cams"), n_cams=3)


def test_load_gives_what_was_written(scene):
    cams = pf.CameraSet.load(scene["model"])
    assert len(cams) == 3
    for cam, want in zip(cams, scene["cams"]):
        assert cam.image == want["name"] and (cam.width, cam.height) == (want["width"], want["height"])
        assert cam.fx == cam.fy == want["f"] and (cam.cx, cam.cy) == (80.0, 60.0)
        assert cam.distortion_model == "none" and not cam.distortion.any()
        assert np.allclose(cam.rotation, want["R"], atol=1e-12)
        assert np.allclose(cam.translation, want["t"], atol=1e-12)
    assert cams[-1].index == 2
    assert any("point" in w.lower() for w in cams.warnings) or cams.warnings == []


def test_project_is_the_pinhole_model(scene, rng):
    cams = pf.CameraSet.load(scene["model"])
    pts = rng.uniform(-1, 1, size=(50, 3)) * [1, 1, 0.3]
    for cam in cams:
        px = cam.project(pts)
        x = pts @ cam.rotation.T + cam.translation
        want = (x[:, :2] / x[:, 2:]) * cam.fx + [cam.cx, cam.cy]
        assert np.allclose(px, want, atol=1e-9)
    behind = cams[0].centre + (cams[0].centre - 0.0)  # farther along the backwards direction
    assert np.isnan(cams.project(0, behind[None, :])).all()


def test_transformed_moves_a_copy(scene, rng):
    cams = pf.CameraSet.load(scene["model"])
    s = pf.Similarity(0.5, look_at((0.3, 0.2, 1.0), (0, 0, 0))[0], np.array([1.0, 2.0, -3.0]))
    moved = cams.transformed(s)
    pts = rng.uniform(-1, 1, size=(20, 3)) * [1, 1, 0.2]
    for i in range(3):
        assert np.allclose(moved.project(i, s.apply(pts)), cams.project(i, pts), atol=1e-9)
        assert np.allclose(moved[i].centre, s.apply(cams[i].centre), atol=1e-12)
        assert np.array_equal(cams[i].rotation, pf.CameraSet.load(scene["model"])[i].rotation)
    cam = cams[0]
    cams.transform(s)
    with pytest.raises(RuntimeError, match="transformed"):
        cam.project(pts)


@pytest.mark.parametrize(
    "name,fmt", [("out.mlp", "mlp"), ("colmap_txt", "colmap"), ("model_bin", "colmap_bin"), ("bundle.out", "bundler")]
)
def test_save_is_what_the_cli_writes(cli, scene, tmp_path, name, fmt):
    import shutil

    cams = pf.CameraSet.load(scene["model"])
    mine, theirs = tmp_path / "py", tmp_path / "cli"
    for d in (mine, theirs):  # the photos beside the files: Bundler reads image sizes from them
        shutil.copytree(scene["photos"], d)
    cams.save(mine / name, fmt)
    cli("cameras", "convert", scene["model"], theirs / name)
    a = sorted(p.relative_to(mine) for p in mine.rglob("*") if p.is_file())
    b = sorted(p.relative_to(theirs) for p in theirs.rglob("*") if p.is_file())
    assert a == b and a
    for rel in a:
        assert (mine / rel).read_bytes() == (theirs / rel).read_bytes(), rel
    back = pf.CameraSet.load(mine / name)
    for c, d in zip(back, cams):
        assert np.allclose(c.rotation, d.rotation, atol=1e-9) and np.allclose(c.centre, d.centre, atol=1e-9)


def test_transformed_save_is_what_cli_transform_writes(cli, scene, tmp_path):
    s = short_decimals(pf.Similarity(1.7, look_at((1.0, 0.2, 0.3), (0, 0, 0))[0], np.array([0.1, -0.2, 0.3])))
    write_transform_json(tmp_path / "t.json", s)
    pf.CameraSet.load(scene["model"]).transformed(s).save(tmp_path / "py.mlp")
    cli("cameras", "transform", scene["model"], "--transform", tmp_path / "t.json", tmp_path / "cli.mlp")
    mine, theirs = pf.CameraSet.load(tmp_path / "py.mlp"), pf.CameraSet.load(tmp_path / "cli.mlp")
    for a, b in zip(mine, theirs):
        assert np.abs(a.rotation - b.rotation).max() <= 1e-12
        assert np.abs(a.translation - b.translation).max() <= 1e-12 * max(1.0, np.abs(b.translation).max())
        assert (a.fx, a.fy, a.cx, a.cy) == (b.fx, b.fy, b.cx, b.cy)


def test_errors(scene, tmp_path):
    with pytest.raises(pf.PhotofuseIOError) as e:
        pf.CameraSet.load(tmp_path / "nothing_here")
    assert e.value.status == 200 and "nothing_here" in e.value.message
    bad = tmp_path / "bad"
    write_colmap(bad, [dict(name="a.png", width=10, height=10, f=10.0, R=np.eye(3), t=np.zeros(3))])
    (bad / "images.txt").write_text("1 1 0 0 0 0 0 zero 1 a.png\n\n")
    with pytest.raises(pf.ParseError) as e:
        pf.CameraSet.load(bad)
    assert "images.txt" in e.value.message and "line 1" in e.value.message
    cams = pf.CameraSet.load(scene["model"])
    with pytest.raises(IndexError, match="3 cameras"):
        cams[3]
    with pytest.raises(pf.InvalidArgumentError, match="int"):
        cams["0"]
    with pytest.raises(pf.InvalidArgumentError, match="format"):
        cams.save(tmp_path / "x.mlp", "ply")
    with pytest.raises(pf.InvalidArgumentError, match="end in .out"):
        cams.save(tmp_path / "x.mlp", "bundler")
    with pytest.raises(pf.InvalidArgumentError, match="`path`"):
        pf.CameraSet.load(3)
    with pytest.raises(pf.InvalidArgumentError, match="`points`"):
        cams.project(0, np.zeros((3, 4)))
    with pytest.raises(pf.InvalidArgumentError, match="scale"):
        cams.transform(pf.Similarity(-1.0, np.eye(3), np.zeros(3)))


def _bundler_with_k1_k2(folder, scene, k1=-0.12, k2=0.02):
    """A Bundler v0.3 file of the scene's cameras with radial distortion, its list.txt naming
    the scene's photos (Bundler's camera looks down -Z with +Y up: R and t flip rows 2, 3)."""
    from pathlib import Path

    folder = Path(folder)
    flip = np.diag([1.0, -1.0, -1.0])
    lines = ["# Bundle file v0.3", f"{len(scene['cams'])} 0"]
    for c in scene["cams"]:
        lines.append(f"{float(c['f'])!r} {k1!r} {k2!r}")
        lines += [" ".join(repr(float(v)) for v in row) for row in flip @ c["R"]]
        lines.append(" ".join(repr(float(v)) for v in flip @ c["t"]))
    (folder / "bundle.out").write_text("\n".join(lines) + "\n")
    (folder / "list.txt").write_text("".join(f"{p}\n" for p in scene["paths"]))
    return folder / "bundle.out"


def test_save_mlp_with_distortion_writes_undistorted_copies(cli, scene, tmp_path):
    out = _bundler_with_k1_k2(tmp_path, scene)
    cams = pf.CameraSet.load(out)
    assert cams[0].distortion_model == "bundler" and cams[0].distortion[0] == -0.12
    with pytest.raises(pf.UnsupportedError, match="undistort_to"):
        cams.save(tmp_path / "plain.mlp")
    assert not (tmp_path / "plain.mlp").exists()
    mine, theirs = tmp_path / "py", tmp_path / "cli"
    mine.mkdir()
    cams.save(mine / "x.mlp", undistort_to=mine / "x_undistorted")
    theirs.mkdir()
    cli("cameras", "convert", out, theirs / "x.mlp")
    # The same files as `photofuse cameras convert` writes (its default folder is <stem>_undistorted).
    a = sorted(p.relative_to(mine) for p in mine.rglob("*") if p.is_file())
    b = sorted(p.relative_to(theirs) for p in theirs.rglob("*") if p.is_file())
    assert a == b and len(a) == 1 + len(cams), a
    for rel in a:
        assert (mine / rel).read_bytes() == (theirs / rel).read_bytes(), rel
    back = pf.CameraSet.load(mine / "x.mlp")
    pts = np.array([[0.3, -0.2, 0.0], [-0.5, 0.4, 0.0]])
    for c, d in zip(back, cams):
        assert c.distortion_model == "none" and c.image.startswith("x_undistorted/")
        assert (c.cx, c.cy) == (c.width / 2, c.height / 2) and c.fx == d.fx
        assert c.width > d.width and c.height > d.height, "barrel distortion: the canvas grows"
        assert (mine / c.image).is_file()
        assert np.allclose(c.centre, d.centre, atol=1e-9)
        # The same ray: through the pinhole camera, the point lies where the undistorted
        # distorted pixel would (radially farther out than the distorted pixel for k1 < 0).
        r_copy = np.linalg.norm(c.project(pts) - [c.cx, c.cy], axis=1)
        r_photo = np.linalg.norm(d.project(pts) - [d.cx, d.cy], axis=1)
        assert (r_copy > r_photo).all()
    # Photos found through `images`; a folder without them is named in the error.
    with pytest.raises(pf.PhotofuseIOError, match="view00.png"):
        cams.save(tmp_path / "y.mlp", undistort_to=tmp_path / "u", images=tmp_path / "no_photos_here")
    cams.save(tmp_path / "z.mlp", undistort_to=tmp_path / "u", images=scene["photos"])
    assert (tmp_path / "u" / "view00.png").is_file()
    with pytest.raises(pf.InvalidArgumentError, match=".mlp"):
        cams.save(tmp_path / "model_txt", undistort_to=tmp_path / "u")
    with pytest.raises(pf.InvalidArgumentError, match="undistort_to"):
        cams.save(tmp_path / "w.mlp", images=scene["photos"])
