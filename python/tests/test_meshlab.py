"""photofuse.meshlab on a real pymeshlab.MeshSet, and the example script."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
pymeshlab = (
    pytest.importorskip("pymeshlab", reason="needs pymeshlab: pip install './python[test]' (or pip install pymeshlab)")
    if not os.environ.get("CI")
    else __import__("pymeshlab")
)

import photofuse as pf  # noqa: E402
import photofuse.meshlab as pml  # noqa: E402

from conftest import REPO, albedo, asymmetric_cloud, make_plane_scene, plane_mesh, random_rotation, write_ply  # noqa: E402


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    """A MeshLab project as MeshLab saves one: the mesh layer and the aligned rasters."""
    d = tmp_path_factory.mktemp("mlp")
    s = make_plane_scene(d, n_cams=3)
    v, f = plane_mesh(41)
    write_ply(d / "mesh.ply", v.astype(np.float32), f)
    mlp = Path(s["photos"]) / "project.mlp"
    pf.CameraSet.load(s["model"]).save(mlp)
    text = mlp.read_text()
    group = (' <MeshGroup>\n  <MLMesh label="mesh.ply" filename="../mesh.ply" visible="1">\n'
             '   <MLMatrix44>\n1 0 0 0 \n0 1 0 0 \n0 0 1 0 \n0 0 0 1 \n</MLMatrix44>\n  </MLMesh>\n </MeshGroup>\n')
    if "<MeshGroup" in text:
        start, end = text.index(" <MeshGroup"), text.index("</MeshGroup>") + len("</MeshGroup>\n")
        text = text[:start] + group + text[end:]
    else:
        at = text.index(" <RasterGroup")
        text = text[:at] + group + text[at:]
    mlp.write_text(text)
    s.update(mlp=str(mlp), vertices=v, faces=f, dir=d)
    return s


def test_colorize_adds_a_coloured_mesh_and_keeps_the_input(project):
    ms = pymeshlab.MeshSet()
    ms.load_project(project["mlp"])
    assert ms.mesh_number() == 1 and ms.raster_number() == 3
    before = ms.current_mesh().vertex_matrix().copy()
    had_colour = ms.current_mesh().has_vertex_color()
    input_id = ms.current_mesh_id()
    new_id, result = pml.colorize(ms, cameras=project["mlp"], correction="consensus")
    assert ms.mesh_number() == 2 and ms.current_mesh_id() == new_id != input_id
    inp = ms.mesh(input_id)
    assert np.array_equal(inp.vertex_matrix(), before) and inp.has_vertex_color() == had_colour
    out = ms.mesh(new_id)
    assert np.array_equal(out.vertex_matrix(), before)
    assert np.array_equal(out.face_matrix(), inp.face_matrix())
    rgb = np.round(out.vertex_color_matrix()[:, :3] * 255).astype(np.uint8)
    assert np.array_equal(rgb, result.colors)
    assert np.allclose(out.vertex_custom_scalar_attribute_array(pml.WEIGHT_SUM), result.weight_sum, rtol=1e-6)
    assert np.array_equal(out.vertex_custom_scalar_attribute_array(pml.N_PHOTOS), result.n_photos)
    # The same as photofuse.colorize on the same vertices, faces and project.
    direct = pf.colorize(project["vertices"].astype(np.float32), project["faces"], cameras=project["mlp"])
    assert np.array_equal(direct.colors, result.colors)
    # A given mesh id (the blend without correction recovers the albedo); bad ids are named.
    again_id, again = pml.colorize(ms, cameras=project["mlp"], mesh_id=input_id, correction="off", name="blend")
    assert ms.mesh(again_id).label() == "blend" and ms.mesh_number() == 3
    v = project["vertices"]
    inside = (np.abs(v[:, 0]) < 0.8) & (np.abs(v[:, 1]) < 0.8)
    assert np.abs(again.colors_float[inside] - albedo(v[inside, 0], v[inside, 1])).max() < 3 / 255
    with pytest.raises(pf.InvalidArgumentError, match="`mesh_id` 99"):
        pml.colorize(ms, cameras=project["mlp"], mesh_id=99)


def test_register_moves_the_source_mesh(project):
    rng = np.random.default_rng(3)
    target = asymmetric_cloud(rng, 8000)
    truth = pf.Similarity(1.8, random_rotation(rng), np.array([0.5, 0.1, -0.7]))
    source = truth.inverse().apply(target[rng.choice(8000, 3000, replace=False)])
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=target), "scan")
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=source), "sfm")
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=target[:10]), "other")
    tgt_id, src_id, other = 0, 1, 2
    ms.set_current_mesh(other)
    reg = pml.register(ms, src_id, tgt_id)
    assert ms.current_mesh_id() == other
    assert abs(reg.scale / truth.scale - 1) < 2e-3
    direct = pf.register(source, target)
    assert np.array_equal(direct.matrix, reg.matrix)
    moved = ms.mesh(src_id).transformed_vertex_matrix()
    assert np.abs(moved - reg.apply(source)).max() < 1e-9 * np.abs(moved).max() + 1e-9
    assert np.array_equal(ms.mesh(tgt_id).vertex_matrix(), target)
    with pytest.raises(pf.InvalidArgumentError, match="same mesh"):
        pml.register(ms, 0, 0)
    with pytest.raises(pf.InvalidArgumentError, match="`target_id` 7"):
        pml.register(ms, 0, 7)


def test_example_script_runs_the_meshlab_chain(project, tmp_path):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, str(REPO / "examples" / "meshlab_colorize.py"), project["mlp"], str(out)],
                       capture_output=True, text=True, env={**os.environ, "QT_QPA_PLATFORM": "offscreen"})
    assert r.returncode == 0, r.stderr
    assert "coloured" in r.stdout
    assert (out / "coloured.ply").is_file() and (out / "project.mlp").is_file()
    ms = pymeshlab.MeshSet()
    ms.load_project(str(out / "project.mlp"))
    assert ms.mesh_number() == 1 and ms.raster_number() == 3
    assert ms.current_mesh().has_vertex_color() and ms.current_mesh().vertex_number() == len(project["vertices"])
    back = pf.CameraSet.load(out / "project.mlp")
    orig = pf.CameraSet.load(project["mlp"])
    assert len(back) == 3
    for a, b in zip(back, orig):
        assert np.allclose(a.centre, b.centre, atol=1e-4) and np.allclose(a.rotation, b.rotation, atol=1e-5)
        assert abs(a.fx - b.fx) < 1e-3 * b.fx


def test_a_layer_matrix_is_applied(project, tmp_path):
    """A mesh stored in its own frame with the layer matrix placing it: photofuse colours it
    where MeshLab shows it, and the new mesh gets the same matrix."""
    shift = np.array([0.25, -0.5, 2.0])
    write_ply(tmp_path / "moved.ply", (project["vertices"] - shift).astype(np.float32), project["faces"])
    text = Path(project["mlp"]).read_text()
    text = text.replace('filename="../mesh.ply"', f'filename="{tmp_path / "moved.ply"}"')
    text = text.replace("1 0 0 0 \n0 1 0 0 \n0 0 1 0 \n", f"1 0 0 {shift[0]} \n0 1 0 {shift[1]} \n0 0 1 {shift[2]} \n")
    mlp = Path(project["photos"]) / "moved.mlp"
    mlp.write_text(text)
    ms = pymeshlab.MeshSet()
    ms.load_project(str(mlp))
    assert np.allclose(ms.current_mesh().transform_matrix()[:3, 3], shift)
    new_id, result = pml.colorize(ms, cameras=str(mlp), correction="off")
    v = project["vertices"]
    inside = (np.abs(v[:, 0]) < 0.8) & (np.abs(v[:, 1]) < 0.8)
    assert (result.n_photos[inside] == 3).all()
    assert np.abs(result.colors_float[inside] - albedo(v[inside, 0], v[inside, 1])).max() < 3 / 255
    assert np.allclose(ms.mesh(new_id).transform_matrix(), ms.mesh(0).transform_matrix())
    assert np.allclose(ms.mesh(new_id).transformed_vertex_matrix(), v, atol=1e-6)


def _cell_textured_soup(rng, n_faces=24, atlases=2, side=64, cell=8, dtype=np.uint8):
    """Disjoint triangles (three vertices each), face i painted a random colour in its own cell
    of atlas i % atlases, its wedge UVs (v down) inside the cell a texel and a half from its
    edges. Returns vertices, faces, wedge UVs, atlases, face_atlas and each face's colour."""
    v = rng.normal(size=(3 * n_faces, 3))
    f = np.arange(3 * n_faces).reshape(n_faces, 3)
    fa = np.arange(n_faces) % atlases
    top = 65535 if dtype == np.uint16 else 255
    colours = rng.integers(0, top + 1, size=(n_faces, 3)).astype(dtype)
    images = [np.zeros((side, side, 3), dtype) for _ in range(atlases)]
    uv = np.zeros((n_faces, 3, 2))
    per_row = side // cell
    for i in range(n_faces):
        k, slot = fa[i], i // atlases
        cx, cy = (slot % per_row) * cell, (slot // per_row) * cell
        images[k][cy:cy + cell, cx:cx + cell] = colours[i]
        corners = [[1.5, 1.5], [6.5, 1.5], [1.5, 6.5]] if i % 2 == 0 else [[6.5, 6.5], [1.5, 6.5], [6.5, 1.5]]
        uv[i] = (np.array([cx, cy]) + np.array(corners)) / side
    return v, f, uv, images, fa, colours


def test_add_textured_mesh_gives_meshlab_the_wedge_uvs_and_textures(rng, tmp_path):
    v, f, uv, images, fa, colours = _cell_textured_soup(rng)
    ms = pymeshlab.MeshSet()
    mesh_id = pml.add_textured_mesh(ms, v, f, uv, images, face_atlas=fa, name="scan", folder=tmp_path)
    assert ms.current_mesh_id() == mesh_id
    m = ms.current_mesh()
    assert m.label() == "scan" and m.has_wedge_tex_coord()
    assert np.array_equal(m.vertex_matrix(), v) and np.array_equal(m.face_matrix(), f), "vertices and faces kept, in order"
    w = m.wedge_tex_coord_matrix().reshape(-1, 3, 2)
    assert np.abs(w[..., 0] - uv[..., 0]).max() < 1e-12
    assert np.abs(w[..., 1] - (1.0 - uv[..., 1])).max() < 1e-12, "MeshLab keeps v up"
    assert {k: (i.width(), i.height()) for k, i in m.textures().items()} == {"scan_0.png": (64, 64), "scan_1.png": (64, 64)}
    # MeshLab's own texture lookup at each corner gives the face's colour: the right atlas per
    # face and the right v.
    ms.compute_color_from_texture_per_vertex()
    got = np.round(ms.current_mesh().vertex_color_matrix()[:, :3] * 255).astype(int).reshape(-1, 3, 3)
    assert np.array_equal(got, np.repeat(colours[:, None, :].astype(int), 3, axis=1))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scan.mtl", "scan.obj", "scan_0.png", "scan_1.png"]


def test_add_textured_mesh_without_a_folder_keeps_the_textures_in_memory(rng, tmp_path):
    v, f, uv, images, fa, _ = _cell_textured_soup(rng, atlases=3, dtype=np.uint16)
    n = rng.normal(size=v.shape)
    ms = pymeshlab.MeshSet()
    pml.add_textured_mesh(ms, v, f, uv, images, face_atlas=fa, normals=n / np.linalg.norm(n, axis=1, keepdims=True))
    m = ms.current_mesh()
    assert m.texture_number() == 3 and m.has_wedge_tex_coord()
    # The temporary folder is gone, and saving writes the textures from memory.
    ms.save_current_mesh(str(tmp_path / "out.obj"))
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".png") == [f"textured_{k}.png" for k in range(3)]


def test_add_textured_mesh_names_bad_arguments(rng):
    v, f, uv, images, fa, _ = _cell_textured_soup(rng)
    ms = pymeshlab.MeshSet()
    bad = [
        (dict(faces=f + len(v)), "`faces` row 0"),
        (dict(wedge_uvs=uv[:-1]), "`wedge_uvs` must be"),
        (dict(atlases=[images[0].astype(np.float32)]), "`atlases[0]`"),
        (dict(face_atlas=fa + 1), "`face_atlas` face 1 names atlas 2 of 2"),
        (dict(name="a b"), "`name`"),
        (dict(atlases=[]), "`atlases` is empty"),
    ]
    for change, message in bad:
        args = dict(vertices=v, faces=f, wedge_uvs=uv, atlases=images, face_atlas=fa)
        args.update(change)
        with pytest.raises(pf.InvalidArgumentError, match=message.replace("[", r"\[").replace("]", r"\]")):
            pml.add_textured_mesh(ms, **args)
    assert ms.mesh_number() == 0
