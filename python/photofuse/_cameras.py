"""Cameras: :class:`CameraSet` over ``pf_camera_set`` (Bundler, COLMAP, MeshLab ``.mlp``)."""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass, field
from typing import Any, Iterator, List, Optional

import numpy as np

from ._arrays import as_path, as_points
from ._errors import InvalidArgumentError, check
from ._lib import DISTORTION_MODELS, lib, pf_camera


@dataclass(frozen=True)
class Camera:
    """One camera in photofuse's convention (COLMAP's): camera X right, Y down, Z forward;
    pixels from the image's top-left corner, pixel centres at +0.5.
    ``x_cam = rotation @ x_world + translation``.

    Attributes:
        index: its place in the set.
        image: the image as the camera file names it (not resolved).
        width, height: image size in pixels.
        fx, fy, cx, cy: focal lengths and principal point in pixels.
        distortion_model: ``"none"``, ``"bundler"``, ``"simple_radial"``, ``"radial"`` or ``"opencv"``.
        distortion: k1, k2, p1, p2 (zeros where the model has fewer).
        rotation, translation: ``camera_from_world``.
    """

    index: int
    image: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion_model: str
    distortion: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    _set: Any = field(default=None, repr=False, compare=False)
    _generation: int = field(default=0, repr=False, compare=False)

    def project(self, points: Any) -> np.ndarray:
        """Pixels (N, 2) of world points (N, 3) through this camera (see :meth:`CameraSet.project`).
        Raises ``RuntimeError`` when its set was moved with :meth:`CameraSet.transform` since."""
        if self._set is None:
            raise RuntimeError("this Camera belongs to no CameraSet")
        if self._set._generation != self._generation:
            raise RuntimeError("the CameraSet was transformed after this Camera was read; read it again")
        return self._set.project(self.index, points)

    @property
    def K(self) -> np.ndarray:
        """The 3 x 3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def centre(self) -> np.ndarray:
        """The camera centre in world coordinates, ``-rotation.T @ translation``."""
        return -(self.rotation.T @ self.translation)

    @property
    def camera_from_world(self) -> np.ndarray:
        """The 4 x 4 pose matrix."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.translation
        return m


class CameraSet:
    """An ordered set of cameras read from a file, and the SfM points the file holds.

    ``len(cams)``, ``cams[i]`` (a :class:`Camera`) and iteration work as on a sequence.
    """

    def __init__(self, _handle: ctypes.c_void_p, path: str):
        self._handle: Optional[ctypes.c_void_p] = _handle
        self.path = path
        self._generation = 0

    @classmethod
    def load(cls, path: "str | os.PathLike") -> "CameraSet":
        """Reads a COLMAP model folder (``cameras.txt`` / ``.bin``), a Bundler ``.out`` (its
        ``list.txt`` beside it; image sizes read from the images) or a MeshLab ``.mlp``.

        Raises:
            PhotofuseIOError: a missing or unreadable file (the message names it).
            ParseError: malformed contents (the message names the file and line).
            UnsupportedError: a camera model photofuse does not read.
        """
        raw = as_path(path, "path")
        handle = ctypes.c_void_p()
        check(lib.pf_camera_set_new_from_file(raw, ctypes.byref(handle)))
        return cls(handle, os.fsdecode(path))

    def __del__(self) -> None:
        h = getattr(self, "_handle", None)
        if h is not None and h.value:
            lib.pf_camera_set_free(h)
            self._handle = None

    def __len__(self) -> int:
        return int(lib.pf_camera_set_len(self._handle))

    def __iter__(self) -> Iterator[Camera]:
        return (self[i] for i in range(len(self)))

    def __getitem__(self, index: int) -> Camera:
        n = len(self)
        i = _index(index, n)
        c = pf_camera()
        check(lib.pf_camera_set_get_camera(self._handle, i, ctypes.byref(c)))
        return Camera(
            index=i,
            image=lib.pf_camera_set_image_path(self._handle, i).decode("utf-8"),
            width=c.width,
            height=c.height,
            fx=c.fx,
            fy=c.fy,
            cx=c.cx,
            cy=c.cy,
            distortion_model=DISTORTION_MODELS.get(c.distortion_model, f"unknown({c.distortion_model})"),
            distortion=np.array(c.distortion[:]),
            rotation=np.array(c.rotation[:]).reshape(3, 3),
            translation=np.array(c.translation[:]),
            _set=self,
            _generation=self._generation,
        )

    def __repr__(self) -> str:
        return f"CameraSet({self.path!r}, {len(self)} cameras)"

    @property
    def warnings(self) -> List[str]:
        """The reader's warnings (skipped cameras, ignored attributes)."""
        n = lib.pf_camera_set_warning_count(self._handle)
        return [lib.pf_camera_set_warning(self._handle, i).decode("utf-8", "replace") for i in range(n)]

    @property
    def image_paths(self) -> List[str]:
        """Each camera's image as the file names it (unresolved)."""
        return [lib.pf_camera_set_image_path(self._handle, i).decode("utf-8") for i in range(len(self))]

    def resolved_image_paths(self) -> List[str]:
        """Each camera's image resolved as ``photofuse colorize`` does without ``--images``:
        relative to the camera file's folder (the model folder for COLMAP)."""
        base = self.path if os.path.isdir(self.path) else os.path.dirname(self.path)
        return [p if os.path.isabs(p) else os.path.join(base, p) for p in self.image_paths]

    def project(self, index: int, points: Any) -> np.ndarray:
        """Pixels (N, 2) of world points (N, 3) through camera ``index``, lens distortion
        applied (top-left origin, pixel centres at +0.5); NaN for points behind the camera."""
        i = _index(index, len(self))
        view, keep = as_points(points, "points")
        out = np.empty((view.count, 2), dtype=np.float64)
        written = ctypes.c_size_t()
        check(
            lib.pf_camera_set_project(
                self._handle, i, ctypes.byref(view), out.ctypes.data if out.size else None, out.size, ctypes.byref(written)
            )
        )
        del keep
        return out

    def copy(self) -> "CameraSet":
        """An independent copy (``pf_camera_set_clone``)."""
        handle = ctypes.c_void_p()
        check(lib.pf_camera_set_clone(self._handle, ctypes.byref(handle)))
        return CameraSet(handle, self.path)

    def transform(self, similarity: Any) -> None:
        """Moves every camera (and the SfM points) in place into the frame ``similarity``
        (``target_from_source``, e.g. a :class:`Registration`) maps this set's world into."""
        from ._registration import Similarity

        s = Similarity.from_any(similarity, "similarity")
        check(lib.pf_camera_set_transform(self._handle, ctypes.byref(s._to_c())))
        self._generation += 1

    def transformed(self, similarity: Any) -> "CameraSet":
        """A moved copy (see :meth:`transform`); this set stays as it is."""
        out = self.copy()
        out.transform(similarity)
        return out

    def save(
        self,
        path: "str | os.PathLike",
        format: "str | None" = None,
        undistort_to: "str | os.PathLike | None" = None,
        images: "str | os.PathLike | None" = None,
    ) -> None:
        """Writes the set. ``format`` is ``"bundler"`` (a ``.out`` path, its image list beside
        it), ``"mlp"`` (a MeshLab project), ``"colmap"`` (a text model folder) or
        ``"colmap_bin"`` (a binary one, whose folder name must end in ``_bin``); None takes it
        from the path as the library does. Cameras a format cannot hold raise
        :class:`UnsupportedError` and nothing is written.

        MeshLab applies no lens distortion, so a ``.mlp`` of cameras with distortion needs
        ``undistort_to``: a folder where undistorted copies of their photos are written
        (``<photo stem>.png``, RGBA, 8 or 16 bits as the photo, alpha 0 where the copy sees no
        photo pixel), shown in the project through pinhole cameras with the same pose and focal
        lengths and the principal point at the copy's centre, so every point lands where the
        distorted camera saw it. The photos are found in the folder ``images`` by file name, or,
        without it, as the camera file names them (:meth:`resolved_image_paths`); a missing one
        raises :class:`PhotofuseIOError` naming it. Cameras without distortion keep their photos."""
        s = os.fsdecode(path)
        if undistort_to is not None:
            if format not in (None, "mlp") or not s.endswith(".mlp"):
                raise InvalidArgumentError(f"`undistort_to` is for MeshLab projects: `path` {s!r} must end in .mlp")
            imgs = None if images is None else as_path(images, "images")
            check(
                lib.pf_camera_set_write_mlp_undistorted(
                    self._handle, as_path(path, "path"), imgs, as_path(undistort_to, "undistort_to")
                )
            )
            return
        if images is not None:
            raise InvalidArgumentError("`images` is only used with `undistort_to`")
        if format is not None:
            want = {
                "bundler": s.endswith(".out"),
                "mlp": s.endswith(".mlp"),
                "colmap": not s.endswith((".out", ".mlp", ".mlb")) and not s.rstrip("/").endswith("_bin"),
                "colmap_bin": s.rstrip("/").endswith("_bin"),
            }
            if format not in want:
                raise InvalidArgumentError(
                    f"`format` must be 'bundler', 'mlp', 'colmap' or 'colmap_bin', not {format!r}"
                )
            if not want[format]:
                rule = {
                    "bundler": "end in .out",
                    "mlp": "end in .mlp",
                    "colmap": "be a folder name not ending in .out, .mlp or _bin",
                    "colmap_bin": "be a folder name ending in _bin",
                }[format]
                raise InvalidArgumentError(f"`path` {s!r} must {rule} for format {format!r}")
        check(lib.pf_camera_set_write(self._handle, as_path(path, "path")))


def _index(index: Any, n: int) -> int:
    if not isinstance(index, (int, np.integer)) or isinstance(index, bool):
        raise InvalidArgumentError(f"a camera index must be an int, not {type(index).__name__}")
    i = int(index)
    if i < 0:
        i += n
    if not 0 <= i < n:
        raise IndexError(f"camera index {index} is out of range: the set has {n} cameras")
    return i
