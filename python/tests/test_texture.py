"""colorize(..., texture=DIR) (``pf_colorize_texture_write``): the folder equals the CLI's
``colorize --texture`` byte for byte on the seeded plane scene, the figures are texture.json's,
the atlas sizes its PNGs', bad input is refused, and photofuse.meshlab loads the textured OBJ
with wedge UVs and its atlas."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import photofuse as pf

from conftest import make_plane_scene, plane_mesh, write_ply

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("plane_tex")
    s = make_plane_scene(d, n_cams=3)
    v, f = plane_mesh(31)
    s["vertices"], s["faces"] = v.astype(np.float32), f
    write_ply(d / "mesh.ply", s["vertices"], f)
    s["mesh"] = str(d / "mesh.ply")
    return s


def _png_size(path):
    with open(path, "rb") as fh:
        head = fh.read(24)
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_texture_folder_is_the_clis_and_the_figures_are_texture_json(cli, scene, tmp_path):
    cli("colorize", "--scan", scene["mesh"], "--cameras", scene["model"], "--images", scene["photos"],
        "--no-correction", "--out", tmp_path / "cli.ply", "--texture", tmp_path / "cli_tex",
        "--max-texture-size", "1024")
    got = pf.colorize(scene["vertices"], scene["faces"], cameras=scene["model"], photos=scene["photos"],
                      correction="off", texture=tmp_path / "py_tex", max_texture_size=1024)
    t = got.texture
    assert isinstance(t, pf.Texture)
    figures = json.loads((tmp_path / "cli_tex" / "texture.json").read_text())
    assert t.atlas_count == figures["atlas_count"] >= 1
    assert [list(s) for s in t.atlas_sizes] == figures["atlas_sizes"]
    for k in ("texel_size", "fill_ratio", "chart_count", "chart_texels", "worst_stretch", "unseen_texels",
              "faces", "vertices"):
        assert getattr(t, k) == figures[k], k
    assert t.faces == len(scene["faces"]) and 0.0 < t.fill_ratio <= 1.0 and t.texel_size > 0
    names = ["model.obj", "model.mtl", "model.glb"] + [f"model_{k}.png" for k in range(t.atlas_count)]
    for name in names:
        assert (tmp_path / "cli_tex" / name).read_bytes() == (tmp_path / "py_tex" / name).read_bytes(), name
    for k, size in enumerate(t.atlas_sizes):
        assert _png_size(tmp_path / "py_tex" / f"model_{k}.png") == size
    # The vertex colours are the ones colorize() gives without a texture.
    plain = pf.colorize(scene["vertices"], scene["faces"], cameras=scene["model"], photos=scene["photos"],
                        correction="off")
    assert plain.texture is None and np.array_equal(plain.colors, got.colors)
    assert np.array_equal(plain.n_photos, got.n_photos) and np.array_equal(plain.colors_float, got.colors_float)
    assert np.array_equal(plain.weight_sum, got.weight_sum)


def test_texture_colours_the_scan_once(scene, tmp_path):
    """With ``texture`` the vertices and the texels come from one engine call
    (``pf_colorize_texture_write_colors``): no separate projection runs, so the projection's
    per-photo progress never fires, only the "project" bracket."""
    stages = []
    got = pf.colorize(scene["vertices"], scene["faces"], cameras=scene["model"], photos=scene["photos"],
                      correction="off", texture=tmp_path / "tex", progress=lambda *a: stages.append(a))
    assert stages == [("project", 0, 1), ("project", 1, 1)]
    assert got.texture is not None and (tmp_path / "tex" / "model.obj").is_file()
    assert (got.n_photos > 0).sum() > len(scene["vertices"]) // 2


def test_bad_texture_input(scene, tmp_path):
    with pytest.raises(pf.InvalidArgumentError, match="need `texture=DIR`"):
        pf.colorize(scene["vertices"], scene["faces"], cameras=scene["model"], photos=scene["photos"], simplify=10)
    with pytest.raises(pf.InvalidArgumentError, match="max_texture_size"):
        pf.colorize(scene["vertices"], scene["faces"], cameras=scene["model"], photos=scene["photos"],
                    correction="off", texture=tmp_path / "t", max_texture_size=1000)
    with pytest.raises(pf.InvalidArgumentError, match="no faces"):
        pf.colorize(scene["vertices"], None, np.tile([0.0, 0.0, 1.0], (len(scene["vertices"]), 1)),
                    cameras=scene["model"], photos=scene["photos"], correction="off", texture=tmp_path / "t")
    with pytest.raises(pf.InvalidArgumentError, match="photos as files"):
        pf.colorize(scene["vertices"], scene["faces"], cameras=scene["model"], photos=scene["arrays"],
                    correction="off", texture=tmp_path / "t")
    assert not (tmp_path / "t").exists()


def test_meshlab_loads_the_textured_mesh_with_wedge_uvs(scene, tmp_path):
    pymeshlab = pytest.importorskip("pymeshlab", reason="needs pymeshlab: pip install pymeshlab")
    from photofuse import meshlab as pml

    ms = pymeshlab.MeshSet()
    m = pymeshlab.Mesh(vertex_matrix=scene["vertices"].astype(np.float64), face_matrix=scene["faces"].astype(np.int32))
    ms.add_mesh(m, "plane")
    coloured_id, result = pml.colorize(ms, cameras=scene["model"], photos=scene["photos"], correction="off",
                                       texture=tmp_path / "tex", max_texture_size=1024)
    t = result.texture
    textured = ms.current_mesh()
    assert ms.current_mesh_id() != coloured_id
    assert textured.has_wedge_tex_coord() and textured.face_number() == t.faces
    assert {k: (i.width(), i.height()) for k, i in textured.textures().items()} == {
        f"model_{k}.png": s for k, s in enumerate(t.atlas_sizes)}
    # MeshLab's own texture lookup gives colours close to photofuse's vertex colours (the same
    # engine colours texels and vertices).
    ms.compute_color_from_texture_per_vertex()
    got = np.asarray(ms.current_mesh().vertex_color_matrix())[:, :3] * 255.0
    seen = result.n_photos > 0
    assert seen.mean() > 0.5
    assert np.median(np.abs(got[seen] - result.colors[seen].astype(np.float64))) < 6.0
    again = pml.load_texture(ms, t.folder)
    assert ms.mesh(again).face_number() == t.faces
