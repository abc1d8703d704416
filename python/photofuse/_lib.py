"""The C ABI of ``libphotofuse`` through :mod:`ctypes`: the structs of ``include/photofuse.h``,
the function signatures, loading the library and checking its ABI version.

Every struct here mirrors the header field by field (``python/tests/test_abi.py`` compares them
with the header). ctypes releases the GIL for the duration of each foreign call.
"""

from __future__ import annotations

import ctypes
import glob
import os
from ctypes import CFUNCTYPE, POINTER, c_bool, c_char_p, c_double, c_int32, c_size_t, c_uint32, c_uint64, c_void_p
from typing import Optional

#: The ABI version this package was written against (``PF_ABI_VERSION`` of ``include/photofuse.h``).
ABI_VERSION = 1

# pf_status
STATUS_OK = 0
# pf_scalar_type
SCALAR_F32 = 1
SCALAR_F64 = 2
# pf_pixel_format
PIXEL_BGR8 = 1
PIXEL_RGB8 = 2
PIXEL_RGB16 = 3
PIXEL_BGRA8 = 4
PIXEL_RGBA8 = 5
# pf_correction_mode
CORRECTION_MODES = {"off": 0, "paper": 1, "consensus": 2}
# pf_stop_reason, named as `transform.json` names them
STOP_REASONS = {1: "converged_parameters", 2: "converged_rmse", 3: "max_iterations"}
# pf_distortion_model
DISTORTION_MODELS = {0: "none", 1: "bundler", 2: "simple_radial", 3: "radial", 4: "opencv"}


class pf_camera(ctypes.Structure):
    _fields_ = [
        ("width", c_uint32),
        ("height", c_uint32),
        ("fx", c_double),
        ("fy", c_double),
        ("cx", c_double),
        ("cy", c_double),
        ("distortion_model", c_uint32),
        ("distortion", c_double * 4),
        ("rotation", c_double * 9),
        ("translation", c_double * 3),
    ]


class pf_points(ctypes.Structure):
    _fields_ = [
        ("data", c_void_p),
        ("count", c_size_t),
        ("stride_bytes", c_size_t),
        ("scalar_type", c_uint32),
    ]


class pf_similarity(ctypes.Structure):
    _fields_ = [
        ("scale", c_double),
        ("rotation", c_double * 9),
        ("translation", c_double * 3),
    ]


class pf_projection_params(ctypes.Structure):
    _fields_ = [
        ("depth_tolerance", c_double),
        ("use_angle", c_bool),
        ("angle_exponent", c_double),
        ("angle_two_sided", c_bool),
        ("use_depth_edges", c_bool),
        ("depth_edge_ratio", c_double),
        ("depth_edge_ramp", c_double),
        ("use_border", c_bool),
        ("border_ramp", c_double),
        ("use_mask", c_bool),
        ("mask_ramp", c_double),
        ("splat_neighbors", c_size_t),
        ("splat_radius_factor", c_double),
        ("best_k", c_size_t),
        ("min_weight", c_double),
        ("exposure_iterations", c_size_t),
        ("correction_mode", c_uint32),
        ("correction_block_px", c_size_t),
        ("correction_search_px", c_double),
        ("correction_max_photos", c_size_t),
        ("correction_flat_std", c_double),
        ("correction_max_anchors", c_size_t),
        ("correction_silhouettes", c_bool),
    ]


class pf_image_view(ctypes.Structure):
    _fields_ = [
        ("data", c_void_p),
        ("width", c_uint32),
        ("height", c_uint32),
        ("row_stride_bytes", c_size_t),
        ("pixel_format", c_uint32),
    ]


class pf_icp_params(ctypes.Structure):
    _fields_ = [
        ("max_iterations", c_uint32),
        ("max_correspondence_distance", c_double),
        ("inlier_multiplier", c_double),
        ("estimate_scale", c_bool),
        ("scale_min", c_double),
        ("scale_max", c_double),
        ("bidirectional", c_bool),
        ("point_to_plane", c_bool),
        ("coarse_alignment", c_bool),
        ("max_samples", c_size_t),
        ("anderson_depth", c_uint32),
        ("translation_delta", c_double),
        ("rotation_delta_rad", c_double),
        ("scale_delta", c_double),
        ("rmse_relative_change", c_double),
    ]


class pf_texture_params(ctypes.Structure):
    _fields_ = [
        ("texel_size", c_double),
        ("max_texels", c_uint64),
        ("max_texture_size", c_uint32),
        ("max_cone_deg", c_double),
        ("simplify_faces", c_size_t),
        ("metres_per_unit", c_double),
        ("depth16", c_bool),
    ]


class pf_texture_result(ctypes.Structure):
    _fields_ = [
        ("texel_size", c_double),
        ("atlas_count", c_size_t),
        ("fill_ratio", c_double),
        ("chart_count", c_size_t),
        ("chart_texels", c_uint64),
        ("worst_stretch", c_double),
        ("unseen_texels", c_uint64),
        ("faces", c_size_t),
        ("vertices", c_size_t),
        ("coloured_points", c_size_t),
        ("vertex_count", c_size_t),
    ]


class pf_icp_result(ctypes.Structure):
    _fields_ = [
        ("target_from_source", pf_similarity),
        ("matrix", c_double * 16),
        ("rmse", c_double),
        ("fitness", c_double),
        ("n_correspondences", c_size_t),
        ("iterations", c_uint32),
        ("stop_reason", c_uint32),
        ("inlier_distance", c_double),
        ("scale_at_bound", c_bool),
    ]


_handle = c_void_p
_status = c_uint32

#: name -> (restype, argtypes), in the header's order.
#: ``pf_progress_fn``: (user_data, stage, done, total) -> 0 to go on, non-zero to cancel.
pf_progress_fn = CFUNCTYPE(c_int32, c_void_p, c_char_p, c_size_t, c_size_t)

#: `pf_project_colors`'s parameters (the progress variant adds the callback and its user data).
_PROJECT_COLORS_ARGS = [
    POINTER(pf_points),
    POINTER(pf_points),
    c_void_p,
    c_size_t,
    _handle,
    POINTER(pf_projection_params),
    c_void_p,
    c_size_t,
    c_void_p,
    c_void_p,
    c_void_p,
    POINTER(c_size_t),
]

SIGNATURES = {
    "pf_camera_set_new_from_file": (_status, [c_char_p, POINTER(_handle)]),
    "pf_camera_set_clone": (_status, [_handle, POINTER(_handle)]),
    "pf_camera_set_free": (None, [_handle]),
    "pf_camera_set_len": (c_size_t, [_handle]),
    "pf_camera_set_warning_count": (c_size_t, [_handle]),
    "pf_camera_set_warning": (c_char_p, [_handle, c_size_t]),
    "pf_camera_set_get_camera": (_status, [_handle, c_size_t, POINTER(pf_camera)]),
    "pf_camera_set_image_path": (c_char_p, [_handle, c_size_t]),
    "pf_camera_set_project": (
        _status,
        [_handle, c_size_t, POINTER(pf_points), c_void_p, c_size_t, POINTER(c_size_t)],
    ),
    "pf_camera_set_transform": (_status, [_handle, POINTER(pf_similarity)]),
    "pf_camera_set_write": (_status, [_handle, c_char_p]),
    "pf_camera_set_write_mlp_undistorted": (_status, [_handle, c_char_p, c_char_p, c_char_p]),
    "pf_last_error_message": (c_char_p, []),
    "pf_mesh_new_from_ply": (_status, [c_char_p, POINTER(_handle)]),
    "pf_mesh_new": (_status, [POINTER(pf_points), POINTER(pf_points), c_void_p, c_size_t, POINTER(_handle)]),
    "pf_mesh_free": (None, [_handle]),
    "pf_mesh_vertex_count": (c_size_t, [_handle]),
    "pf_mesh_face_count": (c_size_t, [_handle]),
    "pf_mesh_has_normals": (c_bool, [_handle]),
    "pf_mesh_color_depth": (c_uint32, [_handle]),
    "pf_mesh_scalar_field_count": (c_size_t, [_handle]),
    "pf_mesh_scalar_field_name": (c_char_p, [_handle, c_size_t]),
    "pf_mesh_copy_xyz_f64": (_status, [_handle, c_void_p, c_size_t, POINTER(c_size_t)]),
    "pf_mesh_copy_xyz_f32": (_status, [_handle, c_void_p, c_size_t, POINTER(c_size_t)]),
    "pf_mesh_copy_faces": (_status, [_handle, c_void_p, c_size_t, POINTER(c_size_t)]),
    "pf_mesh_copy_normals": (_status, [_handle, c_void_p, c_size_t, POINTER(c_size_t)]),
    "pf_mesh_copy_rgb8": (_status, [_handle, c_void_p, c_size_t, POINTER(c_size_t)]),
    "pf_mesh_copy_rgb16": (_status, [_handle, c_void_p, c_size_t, POINTER(c_size_t)]),
    "pf_mesh_copy_scalar_field": (_status, [_handle, c_size_t, c_void_p, c_size_t, POINTER(c_size_t)]),
    "pf_mesh_set_rgb8": (_status, [_handle, c_void_p, c_size_t]),
    "pf_mesh_set_rgb16": (_status, [_handle, c_void_p, c_size_t]),
    "pf_mesh_add_scalar_field": (_status, [_handle, c_char_p, c_void_p, c_size_t]),
    "pf_mesh_write_ply": (_status, [_handle, c_char_p, c_bool]),
    "pf_projection_params_default": (pf_projection_params, []),
    "pf_photo_set_new": (_status, [POINTER(_handle)]),
    "pf_photo_set_free": (None, [_handle]),
    "pf_photo_set_len": (c_size_t, [_handle]),
    "pf_photo_set_add_file": (_status, [_handle, _handle, c_size_t, c_char_p]),
    "pf_photo_set_add_image": (_status, [_handle, _handle, c_size_t, POINTER(pf_image_view)]),
    "pf_photo_set_set_mask_file": (_status, [_handle, c_size_t, c_char_p]),
    "pf_photo_set_set_mask": (_status, [_handle, c_size_t, c_void_p, c_uint32, c_uint32, c_size_t]),
    "pf_project_colors": (_status, _PROJECT_COLORS_ARGS),
    "pf_project_colors_with_progress": (_status, _PROJECT_COLORS_ARGS + [pf_progress_fn, c_void_p]),
    "pf_texture_params_default": (pf_texture_params, []),
    "pf_colorize_texture_write": (
        _status,
        [_handle, _handle, c_char_p, c_char_p, POINTER(pf_projection_params), POINTER(pf_texture_params), c_char_p,
         c_char_p, POINTER(pf_texture_result)],
    ),
    "pf_colorize_texture_write_colors": (
        _status,
        [_handle, _handle, c_char_p, c_char_p, POINTER(pf_projection_params), POINTER(pf_texture_params), c_char_p,
         POINTER(pf_texture_result), c_void_p, c_size_t, c_void_p, c_void_p, c_void_p, POINTER(c_size_t)],
    ),
    "pf_texture_dir_atlas_sizes": (_status, [c_char_p, c_void_p, c_size_t, POINTER(c_size_t)]),
    "pf_icp_params_default": (pf_icp_params, []),
    "pf_register": (
        _status,
        [POINTER(pf_points), POINTER(pf_points), POINTER(pf_icp_params), POINTER(pf_similarity), POINTER(pf_icp_result)],
    ),
    "pf_status_str": (c_char_p, [c_uint32]),
    "pf_version_string": (c_char_p, []),
    "pf_abi_version": (c_uint32, []),
}

__all__ = ["ABI_VERSION", "LibraryVersionError", "load_library", "lib", "library_path"]


#: id(CDLL) -> the path it was loaded from.
_LOADED_FROM: "dict[int, str]" = {}


class LibraryVersionError(ImportError):
    """The shared library found implements another ABI version than this package."""


def _candidates() -> list:
    env = os.environ.get("PHOTOFUSE_LIBRARY")
    if env:
        return [env]
    here = os.path.dirname(os.path.abspath(__file__))
    found = []
    # The wheel's copy (maturin names it _native/lib_native.so), then a library placed by hand.
    for pattern in (os.path.join("_native", "lib_native.*"), "libphotofuse*.so*", "libphotofuse*.dylib", "photofuse*.dll"):
        found.extend(sorted(glob.glob(os.path.join(here, pattern))))
    return found


def load_library(path: Optional[str] = None) -> ctypes.CDLL:
    """Loads ``libphotofuse`` (``path``, else ``$PHOTOFUSE_LIBRARY``, else the copy inside this
    package), checks its ABI version against :data:`ABI_VERSION` and declares every function.

    Raises :class:`LibraryVersionError` (an :class:`ImportError`) naming both versions when the
    library implements another ABI, and :class:`ImportError` when no library is found.
    """
    paths = [path] if path else _candidates()
    if not paths:
        raise ImportError(
            "photofuse: no libphotofuse shared library inside the package; reinstall it "
            "(pip install ./python) or set PHOTOFUSE_LIBRARY to the library's path"
        )
    errors = []
    for p in paths:
        try:
            cdll = ctypes.CDLL(p)
        except OSError as e:
            errors.append(f"{p}: {e}")
            continue
        try:
            abi = cdll.pf_abi_version
        except AttributeError:
            errors.append(f"{p}: not a photofuse library (no pf_abi_version)")
            continue
        abi.restype = c_uint32
        abi.argtypes = []
        found = abi()
        if found != ABI_VERSION:
            version = "unknown"
            if hasattr(cdll, "pf_version_string"):
                cdll.pf_version_string.restype = c_char_p
                version = cdll.pf_version_string().decode("utf-8", "replace")
            raise LibraryVersionError(
                f"photofuse: the library {p} implements ABI version {found} (release {version}), "
                f"but this Python package needs ABI version {ABI_VERSION}; rebuild and reinstall "
                "the package from the same checkout as the library"
            )
        missing = [name for name in SIGNATURES if not hasattr(cdll, name)]
        if missing:
            raise LibraryVersionError(f"photofuse: the library {p} lacks {', '.join(missing)}")
        for name, (restype, argtypes) in SIGNATURES.items():
            fn = getattr(cdll, name)
            fn.restype = restype
            fn.argtypes = argtypes
        _LOADED_FROM[id(cdll)] = p
        return cdll
    raise ImportError("photofuse: could not load libphotofuse: " + "; ".join(errors))


lib = load_library()
#: Where the loaded library is.
library_path: str = _LOADED_FROM[id(lib)]
