"""numpy arrays as ABI views: (N, 3) float32/float64 points pass as ``pf_points`` without a
copy whenever each row's three values are contiguous (any row stride, C or Fortran layouts of
other shapes are copied once)."""

from __future__ import annotations

import os
from typing import Any, Tuple

import numpy as np

from ._errors import InvalidArgumentError, NonFiniteInputError
from ._lib import SCALAR_F32, SCALAR_F64, pf_points


def as_points(value: Any, name: str, *, check_finite: bool = True) -> Tuple[pf_points, np.ndarray]:
    """A ``pf_points`` view of an (N, 3) float array and the array it borrows (keep it alive
    for the call). Rows whose x, y, z are consecutive scalars (any row stride, e.g. a column
    slice of an (N, 6) array) pass as they are; other layouts (Fortran order, a column
    stride) are copied once, since the ABI reads three consecutive scalars per point.
    Integer arrays are refused; non-float arrays raise :class:`InvalidArgumentError`."""
    try:
        arr = value if isinstance(value, np.ndarray) else np.asarray(value)
    except (TypeError, ValueError) as e:
        raise InvalidArgumentError(f"`{name}` is not an (N, 3) array: {e}") from None
    if arr.dtype.kind != "f":
        raise InvalidArgumentError(f"`{name}` must hold float32 or float64 values, not {arr.dtype}")
    if arr.dtype not in (np.float32, np.float64):
        arr = arr.astype(np.float64)  # float16, long double, or another byte order
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidArgumentError(f"`{name}` must have shape (N, 3), not {arr.shape}")
    if check_finite and arr.size and not np.isfinite(arr).all():
        bad = int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])
        raise NonFiniteInputError(f"`{name}`: point {bad} has a non-finite coordinate {arr[bad].tolist()}")
    item = arr.dtype.itemsize
    if arr.shape[0] > 0 and (arr.strides[1] != item or arr.strides[0] < 3 * item):
        arr = np.ascontiguousarray(arr)
    view = pf_points(
        arr.ctypes.data if arr.shape[0] else None,
        arr.shape[0],
        arr.strides[0] if arr.shape[0] > 1 else 3 * item,
        SCALAR_F32 if arr.dtype == np.float32 else SCALAR_F64,
    )
    return view, arr


def as_path(value: Any, name: str) -> bytes:
    """A path argument as NUL-free UTF-8 bytes."""
    if not isinstance(value, (str, bytes, os.PathLike)):
        raise InvalidArgumentError(f"`{name}` must be a path (str or os.PathLike), not {type(value).__name__}")
    s = os.fsdecode(value)
    if not s:
        raise InvalidArgumentError(f"`{name}` is empty")
    if "\0" in s:
        raise InvalidArgumentError(f"`{name}` holds a NUL character")
    return s.encode("utf-8")
