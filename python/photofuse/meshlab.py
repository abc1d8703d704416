"""photofuse inside PyMeshLab scripts.

``pymeshlab`` is imported only when this module is (``pip install pymeshlab``; headless, set
``QT_QPA_PLATFORM=offscreen`` before importing it)::

    import pymeshlab, photofuse.meshlab
    ms = pymeshlab.MeshSet()
    ms.load_project("project.mlp")                 # the mesh and its aligned rasters
    new_id, result = photofuse.meshlab.colorize(ms, cameras="project.mlp")
    ms.save_current_mesh("coloured.ply")

Meshes are read in world coordinates (each layer's matrix applied), as MeshLab shows them and as
a project's cameras see them.
"""

from __future__ import annotations

import os
from typing import Any, Optional, Tuple

import numpy as np
import pymeshlab

from . import _colorize, _registration
from ._cameras import CameraSet
from ._errors import InvalidArgumentError

#: Custom per-vertex scalar attributes of the coloured mesh.
WEIGHT_SUM = "photofuse_weight_sum"
N_PHOTOS = "photofuse_n_photos"
DISPLACEMENT = "photofuse_displacement_px"


def _mesh(ms: "pymeshlab.MeshSet", mesh_id: Optional[int], name: str) -> "pymeshlab.Mesh":
    if not isinstance(ms, pymeshlab.MeshSet):
        raise InvalidArgumentError(f"`ms` must be a pymeshlab.MeshSet, not {type(ms).__name__}")
    if mesh_id is None:
        if ms.mesh_number() == 0:
            raise InvalidArgumentError("`ms` holds no mesh")
        return ms.current_mesh()
    if not ms.mesh_id_exists(int(mesh_id)):
        raise InvalidArgumentError(f"`{name}` {mesh_id} is not a mesh of the MeshSet")
    return ms.mesh(int(mesh_id))


def world_vertices(mesh: "pymeshlab.Mesh") -> np.ndarray:
    """The vertices with the layer's matrix applied (float64, (N, 3))."""
    return np.asarray(mesh.transformed_vertex_matrix(), dtype=np.float64)


def colorize(
    ms: "pymeshlab.MeshSet",
    *,
    cameras: Any,
    photos: Any = None,
    mesh_id: Optional[int] = None,
    name: Optional[str] = None,
    **kwargs: Any,
) -> Tuple[int, "_colorize.Colorization"]:
    """Colours the current mesh of ``ms`` (or mesh ``mesh_id``) and adds the result as a new
    mesh (made current): the same vertices, faces and matrix, vertex colours, the weight sum as
    vertex quality, and custom vertex scalar attributes ``photofuse_weight_sum``,
    ``photofuse_n_photos`` and ``photofuse_displacement_px``. The input mesh is not touched.

    Args:
        ms: the MeshSet.
        cameras: a :class:`~photofuse.CameraSet` or a camera file; a ``.mlp`` that ``ms``
            loaded with ``load_project`` gives the rasters' cameras in the mesh's world.
        photos: as :func:`photofuse.colorize`; None: the images the camera file names.
        mesh_id: the mesh to colour (None: the current one).
        name: the new mesh's name (default: the input's label + ``"_photofuse"``).
        **kwargs: anything else :func:`photofuse.colorize` takes (``correction``, ``masks``, ...).

    Returns:
        ``(new_mesh_id, colorization)``.
    """
    if "depth" in kwargs and kwargs["depth"] != 8:
        raise InvalidArgumentError("MeshLab keeps 8-bit vertex colours: `depth` must be 8")
    src = _mesh(ms, mesh_id, "mesh_id")
    source_id = src.id()
    vertices = world_vertices(src)
    faces = np.asarray(src.face_matrix()) if src.face_number() > 0 else None
    normals = None
    if faces is None and src.vertex_number() > 0:
        n = np.asarray(src.vertex_normal_matrix(), dtype=np.float64)
        a = np.asarray(src.transform_matrix())[:3, :3]
        if n.shape == vertices.shape and np.isfinite(n).all() and (np.linalg.norm(n, axis=1) > 0).all():
            n = n @ np.linalg.inv(a)  # normals transform with the inverse transpose
            normals = n / np.linalg.norm(n, axis=1, keepdims=True)
    result = _colorize.colorize(vertices, faces, normals, cameras=cameras, photos=photos, **kwargs)

    colour = np.ones((len(vertices), 4))
    colour[:, :3] = result.colors / 255.0
    fields = dict(vertex_matrix=np.asarray(src.vertex_matrix(), dtype=np.float64), v_color_matrix=colour,
                  v_scalar_array=result.weight_sum.astype(np.float64))
    if faces is not None:
        fields["face_matrix"] = faces.astype(np.int32)
    if src.vertex_number() and np.asarray(src.vertex_normal_matrix()).shape == vertices.shape:
        fields["v_normals_matrix"] = np.asarray(src.vertex_normal_matrix(), dtype=np.float64)
    out = pymeshlab.Mesh(**fields)
    out.add_vertex_custom_scalar_attribute(result.weight_sum.astype(np.float64), WEIGHT_SUM)
    out.add_vertex_custom_scalar_attribute(result.n_photos.astype(np.float64), N_PHOTOS)
    out.add_vertex_custom_scalar_attribute(result.displacement_px.astype(np.float64), DISPLACEMENT)
    label = name if name is not None else f"{src.label() or 'mesh'}_photofuse"
    ms.add_mesh(out, label, set_as_current=True)
    new_id = ms.current_mesh_id()
    matrix = np.asarray(ms.mesh(source_id).transform_matrix())
    if not np.array_equal(matrix, np.eye(4)):
        ms.set_matrix(transformmatrix=matrix, compose=False, freeze=False)
    return new_id, result


def register(
    ms: "pymeshlab.MeshSet",
    source_id: int,
    target_id: int,
    **kwargs: Any,
) -> "_registration.Registration":
    """Registers mesh ``source_id`` onto mesh ``target_id`` (their vertices in world
    coordinates) with :func:`photofuse.register` and applies the similarity to the source mesh
    in ``ms`` (its vertices are moved; the other meshes and the current mesh stay).

    Returns:
        the :class:`~photofuse.Registration` (``target_from_source`` in world coordinates).
    """
    src = _mesh(ms, source_id, "source_id")
    tgt = _mesh(ms, target_id, "target_id")
    if int(source_id) == int(target_id):
        raise InvalidArgumentError("`source_id` and `target_id` are the same mesh")
    reg = _registration.register(world_vertices(src), world_vertices(tgt), **kwargs)
    current = ms.current_mesh_id() if ms.mesh_number() else None
    ms.set_current_mesh(int(source_id))
    ms.set_matrix(transformmatrix=reg.matrix, compose=True, freeze=True)
    if current is not None:
        ms.set_current_mesh(current)
    return reg


def cameras_of_project(path: "str | os.PathLike") -> CameraSet:
    """The rasters' cameras of a MeshLab project (the same file ``ms.load_project`` read)."""
    return CameraSet.load(path)
