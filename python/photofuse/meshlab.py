"""photofuse inside PyMeshLab scripts.

``pymeshlab`` is imported only when this module is (``pip install pymeshlab``; headless, set
``QT_QPA_PLATFORM=offscreen`` before importing it)::

    import pymeshlab, photofuse.meshlab
    ms = pymeshlab.MeshSet()
    ms.load_project("project.mlp")                 # the mesh and its aligned rasters
    new_id, result = photofuse.meshlab.colorize(ms, cameras="project.mlp")
    ms.save_current_mesh("coloured.ply")

:func:`add_textured_mesh` puts a textured mesh given as arrays (wedge UVs, atlas images) into a
``MeshSet``.

Meshes are read in world coordinates (each layer's matrix applied), as MeshLab shows them and as
a project's cameras see them.
"""

from __future__ import annotations

import os
import struct
import tempfile
import zlib
from pathlib import Path
from typing import Any, Optional, Sequence, Tuple

import numpy as np
import pymeshlab

from . import _colorize, _registration
from ._cameras import CameraSet
from ._errors import InvalidArgumentError, PhotofuseIOError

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
        **kwargs: anything else :func:`photofuse.colorize` takes (``correction``, ``masks``,
            ``texture=DIR``, ...). With ``texture`` the textured mesh written there is loaded as
            one more mesh (:func:`load_texture`, made current) after the coloured one.

    Returns:
        ``(new_mesh_id, colorization)``: the coloured mesh's id (with ``texture``, the textured
        mesh is ``ms.current_mesh_id()``).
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
    if result.texture is not None:
        load_texture(ms, result.texture)
    return new_id, result


def load_texture(ms: "pymeshlab.MeshSet", texture: Any) -> int:
    """Loads the textured mesh of a texture folder (a :class:`~photofuse.Texture` or the folder)
    into ``ms`` (made current) with its wedge texture coordinates and atlases, as MeshLab opens
    ``model.obj``; returns its mesh id. The files stay where they are (MeshLab's filters that
    read a texture again by its path find them)."""
    folder = texture.folder if hasattr(texture, "folder") else os.fsdecode(texture)
    obj = os.path.join(folder, "model.obj")
    if not os.path.isfile(obj):
        raise PhotofuseIOError(f"`texture`: {obj} is missing")
    ms.load_new_mesh(obj)
    return ms.current_mesh_id()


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


def add_textured_mesh(
    ms: "pymeshlab.MeshSet",
    vertices: Any,
    faces: Any,
    wedge_uvs: Any,
    atlases: Sequence[Any],
    *,
    face_atlas: Any = None,
    normals: Any = None,
    name: str = "textured",
    folder: "str | os.PathLike | None" = None,
) -> int:
    """Adds a textured triangle mesh to ``ms`` (made current) with its wedge texture
    coordinates and one texture per atlas, and returns its mesh id.

    PyMeshLab cannot attach an image from memory (``pymeshlab.Mesh`` takes wedge coordinates but
    no texture, and ``pymeshlab.Image`` has no pixels to set), so the mesh is written as OBJ +
    MTL + PNG (the layout photofuse's OBJ writer uses: unlit materials ``atlas_<k>``, ``v``
    flipped up) and loaded with ``ms.load_new_mesh``. Without ``folder`` the files go to a
    temporary folder removed after loading: MeshLab keeps the textures in memory (they show,
    and ``save_current_mesh`` writes them), but the filters that read a texture again by its
    path (``compute_color_from_texture_per_vertex``, ...) need ``folder``, where the files
    stay. Texture names are ``<name>_<k>.png``; the faces keep their order.

    Args:
        vertices: (N, 3) positions.
        faces: (F, 3) vertex indices.
        wedge_uvs: (F, 3, 2) per face corner ``(u, v)`` in [0, 1], ``v`` DOWN from the atlas's
            top row (photofuse's and glTF's convention; MeshLab shows ``1 - v``).
        atlases: images, each (H, W, 3) uint8 or uint16 (16-bit PNG), rows from the top.
        face_atlas: (F,) index of each face's atlas (default: all 0).
        normals: optional (N, 3) per-vertex normals.
        name: the mesh's label, and the stem of the file names (no path separator or space).
        folder: an existing folder to write ``<name>.obj``, ``.mtl`` and ``_<k>.png`` into and
            keep (replacing files of those names); None: a temporary one.
    """
    if not isinstance(ms, pymeshlab.MeshSet):
        raise InvalidArgumentError(f"`ms` must be a pymeshlab.MeshSet, not {type(ms).__name__}")
    if not name or any(c in name for c in "/\\ \t\n\r") or name.startswith("."):
        raise InvalidArgumentError(f"`name` {name!r}: a file name stem without path separators, spaces or a leading dot")
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise InvalidArgumentError(f"`vertices` must be (N, 3) with N > 0, not {v.shape}")
    if not np.isfinite(v).all():
        raise InvalidArgumentError(f"`vertices` row {int(np.flatnonzero(~np.isfinite(v).all(axis=1))[0])} is not finite")
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or not np.issubdtype(f.dtype, np.integer):
        raise InvalidArgumentError(f"`faces` must be (F, 3) integers with F > 0, not {f.shape} {f.dtype}")
    bad = np.flatnonzero(((f < 0) | (f >= len(v))).any(axis=1))
    if len(bad):
        raise InvalidArgumentError(f"`faces` row {int(bad[0])} indexes a vertex outside 0..{len(v) - 1}")
    uv = np.asarray(wedge_uvs, dtype=np.float64)
    if uv.shape != (len(f), 3, 2):
        raise InvalidArgumentError(f"`wedge_uvs` must be ({len(f)}, 3, 2), not {uv.shape}")
    if not np.isfinite(uv).all():
        raise InvalidArgumentError(f"`wedge_uvs` face {int(np.flatnonzero(~np.isfinite(uv).all(axis=(1, 2)))[0])} is not finite")
    images = [np.asarray(a) for a in atlases]
    if not images:
        raise InvalidArgumentError("`atlases` is empty: a textured mesh needs at least one atlas image")
    for k, a in enumerate(images):
        if a.ndim != 3 or a.shape[2] != 3 or a.shape[0] == 0 or a.shape[1] == 0 or a.dtype not in (np.uint8, np.uint16):
            raise InvalidArgumentError(f"`atlases[{k}]` must be (H, W, 3) uint8 or uint16, not {a.shape} {a.dtype}")
    fa = np.zeros(len(f), dtype=np.int64) if face_atlas is None else np.asarray(face_atlas)
    if fa.shape != (len(f),) or not np.issubdtype(fa.dtype, np.integer):
        raise InvalidArgumentError(f"`face_atlas` must be ({len(f)},) integers, not {fa.shape} {fa.dtype}")
    bad = np.flatnonzero((fa < 0) | (fa >= len(images)))
    if len(bad):
        raise InvalidArgumentError(f"`face_atlas` face {int(bad[0])} names atlas {int(fa[bad[0]])} of {len(images)}")
    n = None
    if normals is not None:
        n = np.asarray(normals, dtype=np.float64)
        if n.shape != v.shape or not np.isfinite(n).all():
            raise InvalidArgumentError(f"`normals` must be finite and {v.shape}, not {n.shape}")

    tmp = None
    try:
        if folder is None:
            tmp = tempfile.TemporaryDirectory(prefix="photofuse_textured_")
            d = Path(tmp.name)
        else:
            d = Path(folder)
            if not d.is_dir():
                raise InvalidArgumentError(f"`folder` {str(d)!r} is not an existing folder")
        pngs = [f"{name}_{k}.png" for k in range(len(images))]
        files = {png: _png_bytes(a) for png, a in zip(pngs, images)}
        files[f"{name}.mtl"] = "".join(
            f"newmtl atlas_{k}\nKa 0 0 0\nKd 1 1 1\nKs 0 0 0\nd 1\nillum 0\nmap_Kd {png}\n\n" for k, png in enumerate(pngs)).encode()
        lines = [f"mtllib {name}.mtl\n"]
        lines += [f"v {x!r} {y!r} {z!r}\n" for x, y, z in v.tolist()]
        if n is not None:
            lines += [f"vn {x!r} {y!r} {z!r}\n" for x, y, z in n.tolist()]
        # One vt per face corner, v up.
        lines += [f"vt {a!r} {1.0 - b!r}\n" for a, b in uv.reshape(-1, 2).tolist()]
        # The faces in their given order (so face i of the MeshSet's mesh is face i here), a
        # `usemtl` wherever the atlas changes.
        current = None
        for i, k in enumerate(fa.tolist()):
            if k != current:
                lines.append(f"usemtl atlas_{k}\n")
                current = k
            c = [(int(f[i, j]) + 1, 3 * i + j + 1) for j in range(3)]
            lines.append("f " + " ".join(f"{a}/{t}/{a}" if n is not None else f"{a}/{t}" for a, t in c) + "\n")
        files[f"{name}.obj"] = "".join(lines).encode()
        # Each file through a temporary sibling, renamed when all are written.
        staged = []
        try:
            for file, data in files.items():
                t = d / f".{file}.{os.getpid()}.tmp"
                staged.append((t, d / file))
                t.write_bytes(data)
            for t, final in staged:
                os.replace(t, final)
        finally:
            for t, _ in staged:
                t.unlink(missing_ok=True)
        ms.load_new_mesh(str(d / f"{name}.obj"))
    finally:
        if tmp is not None:
            tmp.cleanup()
    mesh = ms.current_mesh()
    mesh.set_label(name)
    return ms.current_mesh_id()


def _png_bytes(a: np.ndarray) -> bytes:
    """An RGB PNG (8 or 16 bits, as the array) with zlib only."""
    h, w = a.shape[:2]
    bits = 16 if a.dtype == np.uint16 else 8
    raw = np.ascontiguousarray(a).astype(">u2").tobytes() if bits == 16 else np.ascontiguousarray(a).tobytes()
    stride = w * 3 * bits // 8
    rows = b"".join(b"\x00" + raw[y * stride:(y + 1) * stride] for y in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, bits, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows, 6)) + chunk(b"IEND", b""))
