"""photofuse: colours 3D scans from photographs (SICP registration, camera formats, colour
projection with local error correction), through the same C ABI as the C++ host.

Quick tour::

    import photofuse as pf
    scan = pf.read_ply("scan.ply")                      # vertices, faces, normals, colors, scalars
    reg = pf.register(sfm_points, scan.vertices)        # (N, 3) float arrays
    cams = pf.CameraSet.load("sparse/0").transformed(reg)
    out = pf.colorize("scan.ply", cameras=cams, photos="photos/")   # as `photofuse colorize`
    out.colors, out.weight_sum, out.n_photos
    pf.write_ply("coloured.ply", scan.vertices, scan.faces, colors=out.colors)

Every failure raises a :class:`photofuse.Error` subclass carrying the library's status and
message. Library calls release the GIL (ctypes), so other Python threads keep running.
"""

from ._lib import ABI_VERSION, LibraryVersionError, library_path
from ._lib import lib as _cdll
from ._errors import (
    DataError,
    Error,
    InternalError,
    InvalidArgumentError,
    NonFiniteInputError,
    ParseError,
    PhotofuseIOError,
    UnsupportedError,
)
from ._registration import Registration, Similarity, icp_defaults, register
from ._cameras import Camera, CameraSet
from ._colorize import Colorization, CorrectionSummary, Texture, colorize, projection_defaults, quantize
from ._mesh import Mesh, read_ply, write_ply

#: The library's release version (``pf_version_string()``).
__version__: str = _cdll.pf_version_string().decode()
#: The loaded library's ABI version (checked equal to :data:`ABI_VERSION` at import).
abi_version: int = int(_cdll.pf_abi_version())

__all__ = [
    "ABI_VERSION",
    "Camera",
    "CameraSet",
    "Colorization",
    "Texture",
    "CorrectionSummary",
    "DataError",
    "Error",
    "InternalError",
    "InvalidArgumentError",
    "LibraryVersionError",
    "Mesh",
    "NonFiniteInputError",
    "ParseError",
    "PhotofuseIOError",
    "Registration",
    "Similarity",
    "UnsupportedError",
    "__version__",
    "abi_version",
    "colorize",
    "icp_defaults",
    "library_path",
    "projection_defaults",
    "quantize",
    "read_ply",
    "register",
    "write_ply",
]
