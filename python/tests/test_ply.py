"""read_ply / write_ply through the library's PLY reader and writer, bad files, and colorize()
given the scan as a file: the CLI's normals, so the CLI's colours bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import photofuse as pf

from conftest import albedo, make_plane_scene, plane_mesh, read_ply_vertices, write_ply


def seeded_mesh(rng, n=200, n_faces=150, big=False):
    """Vertices exact in float32 (or beyond 1e5, which the writer keeps as double), random
    triangles, normals, 8-bit colours and two scalar fields."""
    v = rng.normal(size=(n, 3))
    v = v * 3e5 if big else v.astype(np.float32).astype(np.float64)
    return pf.Mesh(
        vertices=v,
        faces=rng.integers(0, n, size=(n_faces, 3)).astype(np.uint32),
        normals=rng.normal(size=(n, 3)).astype(np.float32),
        colors=rng.integers(0, 256, size=(n, 3)).astype(np.uint8),
        scalars={"quality": rng.random(n).astype(np.float32), "scalar_Intensity": rng.random(n).astype(np.float32)},
    )


def assert_same(a: pf.Mesh, b: pf.Mesh):
    assert a.vertices.dtype == b.vertices.dtype == np.float64
    assert np.array_equal(a.vertices, b.vertices)
    for name in ("faces", "normals", "colors"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert x.dtype == y.dtype and np.array_equal(x, y), name
    assert list(a.scalars) == list(b.scalars)
    for k in a.scalars:
        assert a.scalars[k].dtype == np.float32 and np.array_equal(a.scalars[k], b.scalars[k]), k


def test_round_trip_of_every_field(tmp_path, rng):
    for big in (False, True):
        m = seeded_mesh(rng, big=big)
        path = tmp_path / f"m{int(big)}.ply"
        pf.write_ply(path, m)
        back = pf.read_ply(str(path))
        assert back.faces.dtype == np.uint32 and back.normals.dtype == np.float32
        assert_same(back, m)
        assert b"property double x" in path.read_bytes()[:400] if big else b"property float x" in path.read_bytes()[:400]
        # The same as ascii: the same numbers back.
        pf.write_ply(tmp_path / "a.ply", m, binary=False)
        assert (tmp_path / "a.ply").read_bytes().startswith(b"ply\nformat ascii 1.0\n")
        assert_same(pf.read_ply(tmp_path / "a.ply"), m)
    # Arrays instead of a Mesh; a cloud (no faces) with 16-bit colours and no normals.
    v = rng.normal(size=(50, 3)).astype(np.float32)
    c16 = rng.integers(0, 65536, size=(50, 3)).astype(np.uint16)
    pf.write_ply(tmp_path / "cloud.ply", v, colors=c16, scalars={"scalar_n": np.arange(50)})
    back = pf.read_ply(tmp_path / "cloud.ply")
    assert back.faces is None and back.normals is None
    assert np.array_equal(back.vertices, v.astype(np.float64))
    assert back.colors.dtype == np.uint16 and np.array_equal(back.colors, c16)
    assert np.array_equal(back.scalars["scalar_n"], np.arange(50, dtype=np.float32))
    assert len(back) == 50


def test_reads_files_other_writers_made(tmp_path, rng):
    # The tests' own binary writer (double coordinates, float normals, int faces) ...
    v = rng.normal(size=(40, 3))
    f = rng.integers(0, 40, size=(30, 3))
    n = rng.normal(size=(40, 3)).astype(np.float32)
    write_ply(tmp_path / "own.ply", v, f, n)
    m = pf.read_ply(tmp_path / "own.ply")
    assert np.array_equal(m.vertices, v) and np.array_equal(m.faces, f) and np.array_equal(m.normals, n)
    assert m.colors is None and m.scalars == {}
    # ... and an ascii file as MeshLab writes one, with a quad (fan-triangulated) and an alpha.
    text = (
        "ply\nformat ascii 1.0\ncomment made by hand\nelement vertex 4\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
        "property float quality\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0 255 0 0 255 0.5\n1 0 0 0 255 0 255 1.5\n1 1 0 0 0 255 255 2.5\n0 1 0 9 9 9 255 3.5\n"
        "4 0 1 2 3\n"
    )
    (tmp_path / "ascii.ply").write_text(text)
    m = pf.read_ply(tmp_path / "ascii.ply")
    assert np.array_equal(m.vertices, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    assert m.faces.tolist() == [[0, 1, 2], [0, 2, 3]]
    assert m.colors.tolist() == [[255, 0, 0], [0, 255, 0], [0, 0, 255], [9, 9, 9]]
    assert list(m.scalars) == ["quality"] and m.scalars["quality"].tolist() == [0.5, 1.5, 2.5, 3.5]


def test_bad_files_raise_with_the_file_named(tmp_path, rng):
    missing = tmp_path / "nothing_here.ply"
    with pytest.raises(pf.PhotofuseIOError) as e:
        pf.read_ply(missing)
    assert "nothing_here.ply" in str(e.value) and e.value.status == 200

    m = seeded_mesh(rng)
    pf.write_ply(tmp_path / "whole.ply", m)
    data = (tmp_path / "whole.ply").read_bytes()
    (tmp_path / "cut.ply").write_bytes(data[: len(data) - 100])
    with pytest.raises(pf.ParseError) as e:
        pf.read_ply(tmp_path / "cut.ply")
    assert "cut.ply" in str(e.value) and "truncated" in str(e.value) and e.value.status == 201

    (tmp_path / "notply.ply").write_text("solid stl\n")
    with pytest.raises(pf.ParseError, match="notply.ply.*not a PLY file"):
        pf.read_ply(tmp_path / "notply.ply")

    bad = m.vertices.copy()
    bad[3, 1] = np.nan
    write_ply(tmp_path / "nan.ply", bad, m.faces)
    with pytest.raises(pf.NonFiniteInputError) as e:
        pf.read_ply(tmp_path / "nan.ply")
    assert "nan.ply: point 3" in str(e.value) and e.value.status == 100
    # colorize() given the file raises the same.
    with pytest.raises(pf.NonFiniteInputError, match="nan.ply: point 3"):
        pf.colorize(str(tmp_path / "nan.ply"), cameras="unused")


def test_bad_arrays_for_write_ply(tmp_path, rng):
    m = seeded_mesh(rng)
    out = tmp_path / "out.ply"

    def fails(exc, words, *a, **kw):
        with pytest.raises(exc) as e:
            pf.write_ply(out, *a, **kw)
        for w in words:
            assert w in str(e.value), str(e.value)
        assert not out.exists(), "a failed write left a file"

    fails(pf.InvalidArgumentError, ["`faces`", "face 1"], m.vertices, np.array([[0, 1, 2], [0, 1, 200]]))
    fails(pf.InvalidArgumentError, ["`normals`", "199 normals"], m.vertices, normals=m.normals[1:])
    fails(pf.InvalidArgumentError, ["`colors`", "float64"], m.vertices, colors=m.colors / 255.0)
    fails(pf.InvalidArgumentError, ["`scalars['q']`", "(200,)"], m.vertices, scalars={"q": np.zeros(3)})
    fails(pf.InvalidArgumentError, ["`name`", "whitespace"], m.vertices, scalars={"two words": np.zeros(200)})
    fails(pf.InvalidArgumentError, ["`name`", "standard property name"], m.vertices, scalars={"red": np.zeros(200)})
    bad = m.vertices.copy()
    bad[7] = np.inf
    fails(pf.NonFiniteInputError, ["point 7"], bad)
    fails(pf.InvalidArgumentError, ["not both"], m, m.faces)
    with pytest.raises(pf.PhotofuseIOError, match="no_such_dir"):
        pf.write_ply(tmp_path / "no_such_dir" / "x.ply", m)


# --- colorize() given the scan as a file --------------------------------------------------------


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("scan_files")
    s = make_plane_scene(d, n_cams=3)
    v, f = plane_mesh(41)
    v = v.astype(np.float32).astype(np.float64)
    # Normals stored in the files that are not the plane's: tilted, as a scanner's might be.
    tilt = np.tile(np.array([0.35, -0.2, 1.0], dtype=np.float32), (len(v), 1))
    tilt /= np.linalg.norm(tilt, axis=1, keepdims=True)
    s["v"], s["f"], s["tilt"] = v, f, tilt
    s["mesh"] = str(d / "mesh.ply")  # faces and (tilted) normals
    s["cloud_n"] = str(d / "cloud_n.ply")  # normals, no faces
    s["cloud"] = str(d / "cloud.ply")  # neither
    pf.write_ply(s["mesh"], v, f, tilt)
    pf.write_ply(s["cloud_n"], v, normals=tilt)
    pf.write_ply(s["cloud"], v)
    return s


@pytest.mark.parametrize("kind", ["mesh", "cloud_n", "cloud"])
def test_a_scan_file_colours_as_the_cli_colours_it(cli, scene, tmp_path, kind):
    out_ply = tmp_path / "out.ply"
    cli("colorize", "--scan", scene[kind], "--cameras", scene["model"], "--images", scene["photos"],
        "--out", out_ply, "--no-correction")
    ply = read_ply_vertices(out_ply)
    want = np.stack([ply["red"], ply["green"], ply["blue"]], axis=1)
    got = pf.colorize(scene[kind], cameras=scene["model"], photos=scene["photos"], correction="off")
    assert np.array_equal(got.colors, want)
    assert np.array_equal(got.weight_sum, ply["scalar_weight_sum"])
    assert np.array_equal(got.n_photos.astype(np.float32), ply["scalar_n_photos"])
    # The Mesh read from it is the same scan.
    again = pf.colorize(pf.read_ply(scene[kind]), cameras=scene["model"], photos=scene["photos"], correction="off")
    assert np.array_equal(again.colors_float, got.colors_float)
    if kind == "mesh":
        # The CLI sums face normals and ignores the file's: passing the file's own normals as
        # arrays weights the photos otherwise, and the colours differ.
        m = pf.read_ply(scene[kind])
        own = pf.colorize(m.vertices, m.faces, m.normals, cameras=scene["model"], photos=scene["photos"],
                          correction="off")
        assert not np.array_equal(own.weight_sum, got.weight_sum)
        # Omitted normals are the CLI's.
        omitted = pf.colorize(m.vertices, m.faces, cameras=scene["model"], photos=scene["photos"], correction="off")
        assert np.array_equal(omitted.colors_float, got.colors_float)


def test_a_scan_file_with_the_default_correction_as_the_cli(cli, scene, tmp_path):
    out_ply = tmp_path / "out.ply"
    cli("colorize", "--scan", scene["mesh"], "--cameras", scene["model"], "--images", scene["photos"],
        "--out", out_ply)
    ply = read_ply_vertices(out_ply)
    got = pf.colorize(scene["mesh"], cameras=scene["model"], photos=scene["photos"])
    assert np.array_equal(got.colors, np.stack([ply["red"], ply["green"], ply["blue"]], axis=1))
    assert np.array_equal(got.displacement_px, ply["scalar_displacement_px"])


def test_a_scan_file_recovers_the_albedo(scene):
    out = pf.colorize(scene["mesh"], cameras=scene["model"], photos=scene["photos"], correction="off")
    v = scene["v"]
    inside = (np.abs(v[:, 0]) < 0.8) & (np.abs(v[:, 1]) < 0.8)
    assert (out.n_photos[inside] == 3).all()
    assert np.abs(out.colors_float[inside] - albedo(v[:, 0], v[:, 1])[inside]).max() < 4 / 255


def test_a_scan_file_with_faces_or_normals_too_is_refused(scene):
    with pytest.raises(pf.InvalidArgumentError, match="come from the scan"):
        pf.colorize(scene["mesh"], scene["f"], cameras=scene["model"], photos=scene["photos"])
    with pytest.raises(pf.PhotofuseIOError, match="missing.ply"):
        pf.colorize(scene["mesh"].replace("mesh.ply", "missing.ply"), cameras=scene["model"], photos=scene["photos"])
