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
