"""colorize(): ground truth on a seeded plane scene, photo and mask forms, the CLI on the same
files, progress, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import photofuse as pf

from conftest import albedo, make_plane_scene, plane_mesh, read_ply_vertices, write_colmap, write_png, write_ply


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("plane")
    s = make_plane_scene(d, n_cams=3, masks=True)
    v, f = plane_mesh(61)
    s["vertices"], s["faces"] = v.astype(np.float32), f
    write_ply(d / "mesh.ply", s["vertices"], f)
    s["mesh"] = str(d / "mesh.ply")
    s["dir"] = d
    return s


def interior(v, margin=0.8):
    return (np.abs(v[:, 0]) < margin) & (np.abs(v[:, 1]) < margin)


def test_blend_recovers_the_albedo(scene):
    v = scene["vertices"]
    out = pf.colorize(v, scene["faces"], cameras=scene["model"], photos=scene["paths"], correction="off")
    inside = interior(v)
    assert (out.n_photos[inside] == 3).all()
    want = albedo(v[:, 0].astype(np.float64), v[:, 1].astype(np.float64))
    err = np.abs(out.colors_float[inside] - want[inside]).max()
    assert err < 4 / 255, err
    assert out.colors.dtype == np.uint8 and out.colors.shape == (len(v), 3)
    assert (out.weight_sum[inside] > 0).all()
    assert out.correction.mode == "off" and out.correction.mean_displacement_px == 0.0


def test_arrays_paths_and_bgr_give_the_same_bits(scene):
    args = dict(cameras=pf.CameraSet.load(scene["model"]), correction="off")
    v, f = scene["vertices"], scene["faces"]
    a = pf.colorize(v, f, photos=scene["paths"], **args)
    b = pf.colorize(v, f, photos=scene["arrays"], **args)
    bgr = [np.ascontiguousarray(x[:, :, ::-1]) for x in scene["arrays"]]
    c = pf.colorize(v, f, photos=bgr, bgr=True, **args)
    # Padded rows (a column slice of a wider image) pass without a copy and read the same.
    wide = [np.concatenate([x, np.zeros_like(x[:, :7])], axis=1)[:, : x.shape[1]] for x in scene["arrays"]]
    d = pf.colorize(v, f, photos=wide, **args)
    e = pf.colorize(v, f, photos=scene["photos"], **args)  # a folder, by the cameras' file names
    for o in (b, c, d, e):
        assert np.array_equal(o.colors_float, a.colors_float)
        assert np.array_equal(o.n_photos, a.n_photos)


def test_sixteen_bit_photos(scene, tmp_path):
    cams = pf.CameraSet.load(scene["model"])
    v, f = scene["vertices"], scene["faces"]
    a8 = pf.colorize(v, f, cameras=cams, photos=scene["arrays"], correction="off")
    a16 = [x.astype(np.uint16) * 257 for x in scene["arrays"]]
    o = pf.colorize(v, f, cameras=cams, photos=a16, correction="off", depth=16)
    assert o.colors.dtype == np.uint16
    assert np.abs(o.colors_float - a8.colors_float).max() < 1e-5
    # As BGR too: the ABI has RGB16 only, so that one copy swaps the channels.
    o2 = pf.colorize(v, f, cameras=cams, photos=[x[:, :, ::-1] for x in a16], bgr=True, correction="off")
    assert np.array_equal(o2.colors_float, o.colors_float)


def test_masks_as_arrays_files_folder_and_alpha(scene):
    cams = pf.CameraSet.load(scene["model"])
    v, f = scene["vertices"], scene["faces"]
    base = pf.colorize(v, f, cameras=cams, photos=scene["paths"], correction="off")
    m_arr = pf.colorize(v, f, cameras=cams, photos=scene["paths"], masks=scene["masks"], correction="off")
    m_bool = pf.colorize(v, f, cameras=cams, photos=scene["paths"], masks=[m > 0 for m in scene["masks"]], correction="off")
    m_dir = pf.colorize(v, f, cameras=cams, photos=scene["paths"], masks=scene["mask_dir"], correction="off")
    rgba = [np.dstack([p, m]) for p, m in zip(scene["arrays"], scene["masks"])]
    m_alpha = pf.colorize(v, f, cameras=cams, photos=rgba, correction="off")
    for o in (m_bool, m_dir, m_alpha):
        assert np.array_equal(o.colors_float, m_arr.colors_float)
        assert np.array_equal(o.n_photos, m_arr.n_photos)
    # The masks take away photos from part of the plane, never add any.
    assert (m_arr.n_photos <= base.n_photos).all() and (m_arr.n_photos < base.n_photos).sum() > 100
    # Left columns of the front camera are masked: points seen there lose that photo.
    no_mask = [None, scene["masks"][1], None]
    partial = pf.colorize(v, f, cameras=cams, photos=scene["paths"], masks=no_mask, correction="off")
    assert (partial.n_photos >= m_arr.n_photos).all()


@pytest.mark.parametrize(
    "cli_args,kwargs",
    [
        ([], {}),
        (["--correction", "paper", "--depth16"], {"correction": "paper", "depth": 16}),
        (["--masks", "MASKS", "--best", "2"], {"masks": "MASKS", "best": 2}),
        (["--no-correction"], {"correction": "off"}),
    ],
)
def test_same_colours_as_the_cli(cli, scene, tmp_path, cli_args, kwargs):
    cli_args = [scene["mask_dir"] if a == "MASKS" else a for a in cli_args]
    kwargs = {k: (scene["mask_dir"] if v == "MASKS" else v) for k, v in kwargs.items()}
    out_ply = tmp_path / "out.ply"
    stdout = cli("colorize", "--scan", scene["mesh"], "--cameras", scene["model"], "--images", scene["photos"],
                 "--out", out_ply, *cli_args)
    got = pf.colorize(scene["vertices"], scene["faces"], cameras=scene["model"], photos=scene["photos"], **kwargs)
    ply = read_ply_vertices(out_ply)
    want = np.stack([ply["red"], ply["green"], ply["blue"]], axis=1)
    assert want.dtype == got.colors.dtype
    assert np.array_equal(got.colors, want)
    assert np.array_equal(got.weight_sum, ply["scalar_weight_sum"])
    assert np.array_equal(got.n_photos.astype(np.float32), ply["scalar_n_photos"])
    if "scalar_displacement_px" in ply.dtype.names:
        assert np.array_equal(got.displacement_px, ply["scalar_displacement_px"])
        assert f"mean displacement {got.correction.mean_displacement_px:.2f} px" in stdout


def test_same_colours_as_the_cli_where_the_correction_moves_them(cli, scene, tmp_path):
    """Cameras 1 and 2 moved sideways (about 2 and 4 pixels in their photos): the consensus moves
    pixels, and Python's colours are the CLI's bit for bit, through the same engine."""
    cams = [dict(c) for c in scene["cams"]]
    for k, c in enumerate(cams):
        c["t"] = np.asarray(c["t"], dtype=float) + np.array([0.04 * k, -0.03 * k, 0.0])
    model = tmp_path / "model"
    write_colmap(model, cams)
    out_ply = tmp_path / "out.ply"
    stdout = cli("colorize", "--scan", scene["mesh"], "--cameras", model, "--images", scene["photos"],
                 "--masks", scene["mask_dir"], "--out", out_ply)
    args = (scene["vertices"], scene["faces"])
    got = pf.colorize(*args, cameras=str(model), photos=scene["photos"], masks=scene["mask_dir"])
    off = pf.colorize(*args, cameras=str(model), photos=scene["photos"], masks=scene["mask_dir"], correction="off")
    assert got.correction.mean_displacement_px > 0.3, got.correction.mean_displacement_px
    assert not np.array_equal(got.colors, off.colors)
    ply = read_ply_vertices(out_ply)
    want = np.stack([ply["red"], ply["green"], ply["blue"]], axis=1)
    assert np.array_equal(got.colors, want)
    assert np.array_equal(got.weight_sum, ply["scalar_weight_sum"])
    assert np.array_equal(got.n_photos.astype(np.float32), ply["scalar_n_photos"])
    assert np.array_equal(got.displacement_px, ply["scalar_displacement_px"])
    assert f"mean displacement {got.correction.mean_displacement_px:.2f} px" in stdout


def test_correction_runs_and_reports(scene):
    out = pf.colorize(scene["vertices"], scene["faces"], cameras=scene["model"], photos=scene["paths"])
    assert out.correction.mode == "consensus"
    assert out.correction.mean_displacement_px >= 0 and np.isfinite(out.displacement_px).all()


def test_cloud_without_faces_and_given_normals(scene):
    v = scene["vertices"]
    normals = np.tile([0.0, 0.0, 1.0], (len(v), 1))
    out = pf.colorize(v, None, normals, cameras=scene["model"], photos=scene["paths"], correction="off")
    inside = interior(v, 0.7)
    want = albedo(v[:, 0].astype(np.float64), v[:, 1].astype(np.float64))
    assert (out.n_photos[inside] >= 2).all()
    assert np.abs(out.colors_float[inside] - want[inside]).max() < 6 / 255


def test_progress_and_a_callback_that_raises(scene):
    seen = []
    pf.colorize(scene["vertices"], scene["faces"], cameras=scene["model"], photos=scene["paths"],
                correction="off", progress=lambda stage, done, total: seen.append((stage, done, total)))
    # The photos are reached (and decoded) inside the one library call, which reports them.
    assert seen == [("project", 0, 1), ("photos", 1, 3), ("photos", 2, 3), ("photos", 3, 3), ("project", 1, 1)]

    class Stop(Exception):
        pass

    # Raising in the callback cancels the library call (PF_STATUS_CANCELLED inside) and the
    # exception comes out of colorize itself.
    calls = []

    def stop(stage, done, total):
        calls.append((stage, done))
        if stage == "photos" and done == 2:
            raise Stop("user stop")

    with pytest.raises(Stop, match="user stop"):
        pf.colorize(scene["vertices"], scene["faces"], cameras=scene["model"], photos=scene["paths"], progress=stop)
    assert calls == [("project", 0), ("photos", 1), ("photos", 2)]


def test_bad_input(scene, tmp_path):
    v, f, cams = scene["vertices"], scene["faces"], pf.CameraSet.load(scene["model"])
    ok = dict(cameras=cams, photos=scene["paths"], correction="off")

    def fails(exc, words, *a, **kw):
        with pytest.raises(exc) as e:
            pf.colorize(*a, **{**ok, **kw})
        for w in words:
            assert w in str(e.value), str(e.value)
        return e.value

    fails(pf.InvalidArgumentError, ["`vertices`", "(N, 3)"], v[:, :2], f)
    fails(pf.InvalidArgumentError, ["`vertices`", "float32 or float64"], v.astype(np.int32), f)
    bad = v.copy()
    bad[5] = np.nan
    fails(pf.NonFiniteInputError, ["`vertices`", "point 5"], bad, f)
    fails(pf.InvalidArgumentError, ["`faces`", "face 1"], v, np.array([[0, 1, 2], [0, 1, len(v)]]))
    fails(pf.InvalidArgumentError, ["`faces`", "(F, 3)"], v, f[:, :2])
    fails(pf.InvalidArgumentError, ["`normals`", "normals for"], v, f, np.zeros((3, 3)))
    fails(pf.InvalidArgumentError, ["`photos`", "2 photos for 3 cameras"], v, f, photos=scene["paths"][:2])
    fails(pf.InvalidArgumentError, ["`photos[0]`", "float64"], v, f, photos=[a / 255.0 for a in scene["arrays"]])
    fails(pf.InvalidArgumentError, ["`photos[1]`", "(H, W, 3)"], v, f,
          photos=[scene["arrays"][0], scene["arrays"][1][:, :, :2], scene["arrays"][2]])
    e = fails(pf.InvalidArgumentError, ["`image` is 80x120", "160x120"], v, f,
              photos=[scene["arrays"][0][:, :80]] + scene["arrays"][1:])
    assert e.status == 2
    e = fails(pf.PhotofuseIOError, ["missing.png"], v, f, photos=[str(tmp_path / "missing.png")] + scene["paths"][1:])
    assert e.status == 200
    small = tmp_path / "small.png"
    write_png(small, scene["arrays"][0][:60])
    fails(pf.ParseError, ["small.png", "160x60"], v, f, photos=[str(small)] + scene["paths"][1:])
    fails(pf.InvalidArgumentError, ["mask", "160x60"], v, f, masks=[scene["masks"][0][:60], None, None])
    fails(pf.PhotofuseIOError, ["nomask.png"], v, f, masks=[str(tmp_path / "nomask.png"), None, None])
    fails(pf.ParseError, ["no mask for photo"], v, f, masks=str(tmp_path))
    fails(pf.InvalidArgumentError, ["`correction`", "'sharp'"], v, f, correction="sharp")
    fails(pf.InvalidArgumentError, ["`depth`"], v, f, depth=12)
    fails(pf.InvalidArgumentError, ["unknown parameter `sharpen`"], v, f, sharpen=True)
    fails(pf.InvalidArgumentError, ["block"], v, f, correction="consensus", block=4)


def test_consensus_leaves_the_blend_of_exact_cameras_unchanged(scene):
    # Exact cameras, a smooth texture and the plane's open border against a black background:
    # the correction's held-out check must find nothing to correct.
    v = scene["vertices"]
    off = pf.colorize(v, scene["faces"], cameras=scene["model"], photos=scene["paths"], correction="off")
    on = pf.colorize(v, scene["faces"], cameras=scene["model"], photos=scene["paths"], correction="consensus")
    inside = interior(v)
    assert np.abs(on.colors_float[inside].astype(np.float64) - off.colors_float[inside]).max() < 2 / 255
    assert on.correction.mean_displacement_px < 0.5
