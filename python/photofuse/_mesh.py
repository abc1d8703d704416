"""Scans as PLY files: :func:`read_ply` and :func:`write_ply` over the library's own PLY reader
and writer (``pf_mesh``), the ones ``photofuse colorize`` uses."""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Union

import numpy as np

from ._arrays import as_path, as_points
from ._errors import InvalidArgumentError, check
from ._lib import lib

PathLike = Union[str, "os.PathLike[str]"]


@dataclass
class Mesh:
    """A scan as a PLY file holds it: a mesh's vertices and triangles, or a cloud's points.

    Attributes:
        vertices: (N, 3) float64 coordinates (the file's float or double values, exactly).
        faces: (F, 3) uint32 vertex indices (polygons fan-triangulated), or None for a cloud.
        normals: (N, 3) float32, as the file has them (not normalised), or None.
        colors: (N, 3) uint8 (or uint16 for a file with 16-bit colours), or None.
        scalars: name -> (N,) float32, the file's float and double vertex properties other than
            coordinates, normals and colours (``quality``, CloudCompare's ``scalar_*``), in file
            order.
    """

    vertices: np.ndarray
    faces: Optional[np.ndarray] = None
    normals: Optional[np.ndarray] = None
    colors: Optional[np.ndarray] = None
    scalars: Dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(len(self.vertices))


class _MeshHandle:
    """An owned ``pf_mesh``, freed with the object."""

    def __init__(self) -> None:
        self._handle = ctypes.c_void_p()

    def __del__(self) -> None:
        h = getattr(self, "_handle", None)
        if h is not None and h.value:
            lib.pf_mesh_free(h)
            self._handle = None


def _copy(fn: Any, handle: Any, shape: "tuple[int, ...]", dtype: Any, *lead: Any) -> np.ndarray:
    """An array filled by one ``pf_mesh_copy_*`` call (``lead``: arguments before the buffer)."""
    out = np.empty(shape, dtype=dtype)
    written = ctypes.c_size_t()
    check(fn(handle, *lead, out.ctypes.data if out.size else None, out.size, ctypes.byref(written)))
    return out


def read_ply(path: PathLike) -> Mesh:
    """Reads a PLY file with the library's reader (``pf_mesh_new_from_ply``): ascii, binary
    little- or big-endian; properties matched by name; polygons fan-triangulated.

    Raises:
        PhotofuseIOError: a missing or unreadable file (the message names it).
        ParseError: a malformed or truncated file (the file, element, index and line).
        UnsupportedError: a property type or format photofuse does not read.
        NonFiniteInputError: a NaN or infinite coordinate (the file and the vertex index).
    """
    h = _MeshHandle()
    check(lib.pf_mesh_new_from_ply(as_path(path, "path"), ctypes.byref(h._handle)))
    m = h._handle
    n = int(lib.pf_mesh_vertex_count(m))
    n_faces = int(lib.pf_mesh_face_count(m))
    vertices = _copy(lib.pf_mesh_copy_xyz_f64, m, (n, 3), np.float64)
    faces = _copy(lib.pf_mesh_copy_faces, m, (n_faces, 3), np.uint32) if n_faces else None
    normals = _copy(lib.pf_mesh_copy_normals, m, (n, 3), np.float32) if lib.pf_mesh_has_normals(m) else None
    depth = int(lib.pf_mesh_color_depth(m))
    colors = None
    if depth == 8:
        colors = _copy(lib.pf_mesh_copy_rgb8, m, (n, 3), np.uint8)
    elif depth == 16:
        colors = _copy(lib.pf_mesh_copy_rgb16, m, (n, 3), np.uint16)
    scalars = {}
    for i in range(int(lib.pf_mesh_scalar_field_count(m))):
        name = lib.pf_mesh_scalar_field_name(m, i).decode("utf-8")
        scalars[name] = _copy(lib.pf_mesh_copy_scalar_field, m, (n,), np.float32, i)
    return Mesh(vertices, faces, normals, colors, scalars)


def _faces_array(faces: Any, n: int) -> Optional[np.ndarray]:
    """(F, 3) integer faces as contiguous uint32, checked against ``n`` vertices; None stays None."""
    if faces is None:
        return None
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3:
        raise InvalidArgumentError(f"`faces` must have shape (F, 3), not {f.shape}")
    if f.dtype.kind not in "iu":
        raise InvalidArgumentError(f"`faces` must hold integers, not {f.dtype}")
    if f.size and (f.min() < 0 or f.max() >= n):
        bad = int(np.flatnonzero(((f < 0) | (f >= n)).any(axis=1))[0])
        raise InvalidArgumentError(f"`faces`: face {bad} {f[bad].tolist()} indexes outside the {n} vertices")
    return np.ascontiguousarray(f, dtype=np.uint32)


def _handle_of(mesh: Mesh) -> _MeshHandle:
    """A ``pf_mesh`` holding copies of ``mesh``'s arrays (checked as the writer checks them)."""
    point_view, point_keep = as_points(mesh.vertices, "vertices")
    n = point_view.count
    face_arr = _faces_array(mesh.faces, n)
    normal_view = None
    normal_keep = None
    if mesh.normals is not None:
        normal_view, normal_keep = as_points(mesh.normals, "normals")
        if normal_view.count != n:
            raise InvalidArgumentError(f"`normals`: {normal_view.count} normals for {n} vertices")
    h = _MeshHandle()
    check(
        lib.pf_mesh_new(
            ctypes.byref(point_view),
            ctypes.byref(normal_view) if normal_view is not None else None,
            face_arr.ctypes.data if face_arr is not None and face_arr.size else None,
            0 if face_arr is None else face_arr.shape[0],
            ctypes.byref(h._handle),
        )
    )
    del point_keep, normal_keep
    if mesh.colors is not None:
        c = np.asarray(mesh.colors)
        if c.shape != (n, 3):
            raise InvalidArgumentError(f"`colors` must have shape ({n}, 3), not {c.shape}")
        if c.dtype == np.uint8:
            c = np.ascontiguousarray(c)
            check(lib.pf_mesh_set_rgb8(h._handle, c.ctypes.data if n else None, n))
        elif c.dtype == np.uint16:
            c = np.ascontiguousarray(c, dtype=np.dtype(np.uint16).newbyteorder("="))
            check(lib.pf_mesh_set_rgb16(h._handle, c.ctypes.data if n else None, n))
        else:
            raise InvalidArgumentError(f"`colors` must be uint8 or uint16, not {c.dtype}")
    scalars: Mapping[str, Any] = mesh.scalars or {}
    for name, values in scalars.items():
        if not isinstance(name, str):
            raise InvalidArgumentError(f"`scalars`: a field name must be a str, not {type(name).__name__}")
        v = np.asarray(values)
        if v.dtype.kind not in "fiub":
            raise InvalidArgumentError(f"`scalars[{name!r}]` must hold numbers, not {v.dtype}")
        v = np.ascontiguousarray(v, dtype=np.float32)
        if v.shape != (n,):
            raise InvalidArgumentError(f"`scalars[{name!r}]` must have shape ({n},), not {v.shape}")
        check(lib.pf_mesh_add_scalar_field(h._handle, name.encode("utf-8"), v.ctypes.data if n else None, n))
    return h


def write_ply(
    path: PathLike,
    mesh: Union[Mesh, Any],
    faces: Any = None,
    normals: Any = None,
    colors: Any = None,
    scalars: Optional[Mapping[str, Any]] = None,
    *,
    binary: bool = True,
) -> None:
    """Writes a scan with the library's writer (``pf_mesh_write_ply``), as ``photofuse
    colorize`` writes: binary little-endian PLY (``binary=False``: ascii, the same header and
    values as text, every float as the shortest decimal that reads back as the same value),
    float coordinates (double where a coordinate exceeds 1e5 in magnitude), then normals,
    colours, scalar fields (``property float``) and triangles where given, through a temporary
    file renamed into place (a failure leaves no partial file).

    Args:
        path: the file to write.
        mesh: a :class:`Mesh`, or the (N, 3) float vertices with the other arrays given here:
        faces: (F, 3) integer vertex indices, or None for a cloud.
        normals: (N, 3) floats (stored as float32), or None.
        colors: (N, 3) uint8 or uint16, or None.
        scalars: name -> (N,) numbers (stored as float32); names without whitespace, not a
            standard property name (``x``, ``nx``, ``red``, ...).

    Raises:
        InvalidArgumentError: wrong shapes or dtypes, a face out of range, a bad field name (the
            message names it); NonFiniteInputError for a NaN coordinate.
        PhotofuseIOError: the file cannot be written (the message names it).
    """
    if isinstance(mesh, Mesh):
        if any(a is not None for a in (faces, normals, colors, scalars)):
            raise InvalidArgumentError("write_ply(): give a Mesh, or vertices with faces/normals/colors/scalars, not both")
        m = mesh
    else:
        m = Mesh(mesh, faces, normals, colors, dict(scalars or {}))
    h = _handle_of(m)
    check(lib.pf_mesh_write_ply(h._handle, as_path(path, "path"), bool(binary)))
