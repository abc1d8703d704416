"""Exceptions: one class per group of ``pf_status`` codes, each carrying the status and the
library's message (``pf_last_error_message()``, read right after the failing call)."""

from __future__ import annotations

from typing import Dict, Type

from ._lib import STATUS_OK, lib


class Error(Exception):
    """A photofuse call failed.

    Attributes:
        status: the ``pf_status`` code (0 is never raised), or ``None`` for errors this package
            finds before calling the library.
        status_name: the library's description of the status.
        message: the library's message (it names the argument, file, line or index at fault).
    """

    def __init__(self, message: str, status: "int | None" = None):
        self.status = status
        self.status_name = lib.pf_status_str(status).decode() if status is not None else None
        self.message = message
        text = message if status is None else f"{message} (status {status}: {self.status_name})"
        super().__init__(text)


class InvalidArgumentError(Error, ValueError):
    """A bad argument: NULL, out of range, an unknown enum value, a wrong shape or dtype
    (statuses 1-99)."""


class NonFiniteInputError(InvalidArgumentError):
    """A NaN or infinite coordinate (status 100)."""


class DataError(Error, ValueError):
    """Data the algorithm cannot use: too few points, a degenerate cloud, too few
    correspondences (statuses 101-199)."""


class PhotofuseIOError(Error, OSError):
    """A file could not be read or written (status 200)."""


class ParseError(Error, ValueError):
    """A file's contents are malformed (status 201)."""


class UnsupportedError(Error):
    """A file uses a feature, or a format cannot hold a camera, photofuse does not support
    (status 202)."""


class InternalError(Error, RuntimeError):
    """Cancelled, a panic caught at the boundary, or an internal error (statuses 900+)."""


_BY_STATUS: Dict[int, Type[Error]] = {
    100: NonFiniteInputError,
    200: PhotofuseIOError,
    201: ParseError,
    202: UnsupportedError,
}


def error_class(status: int) -> Type[Error]:
    """The exception class of a status code."""
    if status in _BY_STATUS:
        return _BY_STATUS[status]
    if 1 <= status <= 99:
        return InvalidArgumentError
    if 101 <= status <= 199:
        return DataError
    if 200 <= status <= 299:
        return PhotofuseIOError
    return InternalError


def check(status: int) -> None:
    """Raises the matching :class:`Error` unless ``status`` is OK. Call it right after the
    ``pf_`` call: the message is the calling thread's and lives until its next ``pf_`` call."""
    if status == STATUS_OK:
        return
    raw = lib.pf_last_error_message()
    message = raw.decode("utf-8", "replace") if raw else ""
    raise error_class(status)(message or lib.pf_status_str(status).decode(), status)
