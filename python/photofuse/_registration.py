"""Registration: ``register`` (``pf_register``), :class:`Similarity` and :class:`Registration`."""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field
from typing import Any, Optional, Tuple, Union

import numpy as np

from ._arrays import as_points
from ._errors import InvalidArgumentError, check
from ._lib import STOP_REASONS, lib, pf_icp_params, pf_icp_result, pf_similarity


@dataclass(frozen=True)
class Similarity:
    """x' = scale * rotation @ x + translation. Named by frames: a registration's similarity is
    ``target_from_source``."""

    scale: float
    rotation: np.ndarray
    translation: np.ndarray

    def __post_init__(self) -> None:
        r = np.array(self.rotation, dtype=np.float64)
        t = np.array(self.translation, dtype=np.float64).reshape(-1)
        if r.shape != (3, 3):
            raise InvalidArgumentError(f"`rotation` must have shape (3, 3), not {r.shape}")
        if t.shape != (3,):
            raise InvalidArgumentError(f"`translation` must have 3 values, not {t.shape}")
        s = float(self.scale)
        if not (math.isfinite(s) and s > 0):
            raise InvalidArgumentError(f"`scale` must be finite and > 0, not {s}")
        if not (np.isfinite(r).all() and np.isfinite(t).all()):
            raise InvalidArgumentError("`rotation` and `translation` must be finite")
        r.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "scale", s)
        object.__setattr__(self, "rotation", r)
        object.__setattr__(self, "translation", t)

    @classmethod
    def identity(cls) -> "Similarity":
        return cls(1.0, np.eye(3), np.zeros(3))

    @classmethod
    def from_matrix(cls, matrix: Any) -> "Similarity":
        """From a 4 x 4 homogeneous matrix whose top-left block is scale * rotation."""
        m = np.asarray(matrix, dtype=np.float64)
        if m.shape != (4, 4):
            raise InvalidArgumentError(f"`matrix` must have shape (4, 4), not {m.shape}")
        if not np.allclose(m[3], [0, 0, 0, 1], rtol=0, atol=1e-12):
            raise InvalidArgumentError(f"`matrix`'s last row must be 0, 0, 0, 1, not {m[3].tolist()}")
        a = m[:3, :3]
        det = float(np.linalg.det(a))
        if not det > 0:
            raise InvalidArgumentError(f"`matrix`'s 3 x 3 block has determinant {det}: not a similarity")
        s = det ** (1.0 / 3.0)
        return cls(s, a / s, m[:3, 3])

    @classmethod
    def from_any(cls, value: Any, name: str = "similarity") -> "Similarity":
        """A :class:`Similarity`, a :class:`Registration` (its similarity), a 4 x 4 matrix, or a
        ``(scale, rotation, translation)`` tuple."""
        if isinstance(value, Similarity):
            return value
        if isinstance(value, Registration):
            return value.similarity
        if isinstance(value, tuple) and len(value) == 3:
            return cls(*value)
        try:
            return cls.from_matrix(value)
        except InvalidArgumentError as e:
            raise InvalidArgumentError(f"`{name}`: {e.message}") from None

    @property
    def matrix(self) -> np.ndarray:
        """The 4 x 4 homogeneous matrix."""
        m = np.eye(4)
        m[:3, :3] = self.scale * self.rotation
        m[:3, 3] = self.translation
        return m

    def apply(self, points: Any) -> np.ndarray:
        """Maps (N, 3) points (or one point of 3 values); float64 out."""
        p = np.asarray(points, dtype=np.float64)
        if p.shape == (3,):
            return self.scale * (self.rotation @ p) + self.translation
        if p.ndim != 2 or p.shape[1] != 3:
            raise InvalidArgumentError(f"`points` must have shape (N, 3), not {p.shape}")
        return self.scale * (p @ self.rotation.T) + self.translation

    def inverse(self) -> "Similarity":
        rt = self.rotation.T
        return Similarity(1.0 / self.scale, rt, -(rt @ self.translation) / self.scale)

    def __matmul__(self, other: "Similarity") -> "Similarity":
        """Composition: ``(a @ b).apply(x) == a.apply(b.apply(x))``."""
        return Similarity(
            self.scale * other.scale,
            self.rotation @ other.rotation,
            self.scale * (self.rotation @ other.translation) + self.translation,
        )

    def _to_c(self) -> pf_similarity:
        c = pf_similarity()
        c.scale = self.scale
        c.rotation[:] = self.rotation.reshape(-1).tolist()
        c.translation[:] = self.translation.tolist()
        return c

    @classmethod
    def _from_c(cls, c: pf_similarity) -> "Similarity":
        return cls(c.scale, np.array(c.rotation[:]).reshape(3, 3), np.array(c.translation[:]))


@dataclass(frozen=True)
class Registration:
    """The outcome of :func:`register`: ``target_from_source`` and its figures.

    Attributes:
        similarity: maps source points into the target frame.
        scale, rotation (3 x 3), translation (3,), matrix (4 x 4): the same, unpacked.
        rmse: RMS distance of inlier source points to the target, in target units.
        fitness: fraction of source points with an inlier partner.
        n_correspondences, iterations: counts.
        stop_reason: ``"converged_parameters"``, ``"converged_rmse"`` or ``"max_iterations"``
            (not converging is not an error).
        inlier_distance: the final inlier distance, in target units.
        scale_at_bound: the scale ended on one of its bounds (widen ``scale_bounds``).
    """

    similarity: Similarity
    matrix: np.ndarray = field(repr=False)
    rmse: float
    fitness: float
    n_correspondences: int
    iterations: int
    stop_reason: str
    inlier_distance: float
    scale_at_bound: bool

    @property
    def scale(self) -> float:
        return self.similarity.scale

    @property
    def rotation(self) -> np.ndarray:
        return self.similarity.rotation

    @property
    def translation(self) -> np.ndarray:
        return self.similarity.translation

    def apply(self, points: Any) -> np.ndarray:
        """Maps source-frame (N, 3) points into the target frame (float64)."""
        return self.similarity.apply(points)


def icp_defaults() -> pf_icp_params:
    """The library's default registration parameters (``pf_icp_params_default``)."""
    return lib.pf_icp_params_default()


_PARAM_NAMES = [f[0] for f in pf_icp_params._fields_]


def register(
    source: Any,
    target: Any,
    *,
    init: Union[None, Similarity, "Registration", np.ndarray, Tuple[float, Any, Any]] = None,
    coarse: bool = True,
    scale_bounds: Optional[Tuple[float, float]] = None,
    estimate_scale: bool = True,
    max_iterations: Optional[int] = None,
    **params: Any,
) -> Registration:
    """Registers ``source`` onto ``target`` with bidirectional scale ICP (``pf_register``).

    Args:
        source: (N, 3) float32 or float64 points that move (the SfM cloud). Any row stride
            passes without a copy; other layouts are copied once.
        target: (M, 3) points that stay (the scan).
        init: a start pose (a :class:`Similarity`, a :class:`Registration`, a 4 x 4 matrix or
            ``(scale, rotation, translation)``); refinement starts there and the coarse search
            is skipped.
        coarse: search the start pose when ``init`` is None (False starts from the identity).
        scale_bounds: ``(min, max)`` for the scale; None: the start scale divided and
            multiplied by 4.
        estimate_scale: False keeps the start scale (rigid registration).
        max_iterations: the refinement's iteration cap (None: the library's default).
        **params: any other field of ``pf_icp_params`` by name (``max_correspondence_distance``,
            ``inlier_multiplier``, ``bidirectional``, ``point_to_plane``, ``max_samples``,
            ``anderson_depth``, ``translation_delta``, ``rotation_delta_rad``, ``scale_delta``,
            ``rmse_relative_change``).

    Returns:
        a :class:`Registration`.

    Raises:
        InvalidArgumentError: a wrong shape or dtype, a bad parameter (the message names it).
        NonFiniteInputError: a NaN or infinite coordinate (the message names the point).
        DataError: too few points or correspondences, a degenerate cloud.
    """
    src_view, src_keep = as_points(source, "source")
    tgt_view, tgt_keep = as_points(target, "target")
    p = lib.pf_icp_params_default()
    p.coarse_alignment = bool(coarse)
    p.estimate_scale = bool(estimate_scale)
    if max_iterations is not None:
        if int(max_iterations) < 1:
            raise InvalidArgumentError(f"`max_iterations` must be >= 1, not {max_iterations}")
        p.max_iterations = int(max_iterations)
    if scale_bounds is not None:
        try:
            lo, hi = (float(v) for v in scale_bounds)
        except (TypeError, ValueError):
            raise InvalidArgumentError(f"`scale_bounds` must be (min, max), not {scale_bounds!r}") from None
        if not (0 < lo <= hi and math.isfinite(hi)):
            raise InvalidArgumentError(f"`scale_bounds` must satisfy 0 < min <= max, not ({lo}, {hi})")
        p.scale_min, p.scale_max = lo, hi
    for name, value in params.items():
        if name not in _PARAM_NAMES or name in ("coarse_alignment", "scale_min", "scale_max"):
            raise InvalidArgumentError(f"register() got an unknown parameter `{name}`")
        setattr(p, name, value)
    initial = None
    if init is not None:
        initial = ctypes.byref(Similarity.from_any(init, "init")._to_c())
    out = pf_icp_result()
    check(lib.pf_register(ctypes.byref(src_view), ctypes.byref(tgt_view), ctypes.byref(p), initial, ctypes.byref(out)))
    del src_keep, tgt_keep
    return Registration(
        similarity=Similarity._from_c(out.target_from_source),
        matrix=np.array(out.matrix[:]).reshape(4, 4),
        rmse=out.rmse,
        fitness=out.fitness,
        n_correspondences=out.n_correspondences,
        iterations=out.iterations,
        stop_reason=STOP_REASONS.get(out.stop_reason, f"unknown({out.stop_reason})"),
        inlier_distance=out.inlier_distance,
        scale_at_bound=bool(out.scale_at_bound),
    )
