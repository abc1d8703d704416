"""Colour projection: :func:`colorize` over ``pf_photo_set`` and ``pf_project_colors``."""

from __future__ import annotations

import ctypes
import logging
import os
from dataclasses import dataclass
from typing import Any, Callable, List, Optional, Sequence, Union

import numpy as np

from ._arrays import as_path, as_points
from ._cameras import CameraSet
from ._errors import InvalidArgumentError, PhotofuseIOError, ParseError, check
from ._mesh import Mesh, _faces_array, _handle_of, read_ply
from ._lib import (
    CORRECTION_MODES,
    PIXEL_BGR8,
    PIXEL_BGRA8,
    PIXEL_RGB8,
    PIXEL_RGB16,
    PIXEL_RGBA8,
    lib,
    pf_image_view,
    pf_progress_fn,
    pf_projection_params,
    pf_texture_result,
)

log = logging.getLogger("photofuse")

PhotoLike = Union[str, "os.PathLike[str]", np.ndarray]
Progress = Callable[[str, int, int], None]

_PARAM_NAMES = [f[0] for f in pf_projection_params._fields_]


@dataclass(frozen=True)
class CorrectionSummary:
    """What the local correction did: its mode and the mean displacement it applied over the
    points some photo sees (pixels; 0 without correction), as ``photofuse colorize`` prints."""

    mode: str
    mean_displacement_px: float
    max_displacement_px: float


@dataclass(frozen=True)
class Colorization:
    """The outcome of :func:`colorize`, one row per vertex.

    Attributes:
        colors: (N, 3) uint8 (or uint16 with ``depth=16``), rounded as ``photofuse colorize``
            writes them; black where no photo sees the point (``n_photos == 0`` says so).
        colors_float: (N, 3) float32 in 0..1, as the library computed them.
        weight_sum: (N,) float32, the sum of the blending weights.
        n_photos: (N,) uint16, how many photos contributed (0: unseen).
        displacement_px: (N,) float32, the mean displacement the correction applied.
        correction: the correction's summary.
    """

    colors: np.ndarray
    colors_float: np.ndarray
    weight_sum: np.ndarray
    n_photos: np.ndarray
    displacement_px: np.ndarray
    correction: CorrectionSummary
    #: The texture's figures when ``texture=DIR`` was given, else None.
    texture: "Optional[Texture]" = None

    @property
    def seen(self) -> np.ndarray:
        """(N,) bool: points at least one photo sees."""
        return self.n_photos > 0


@dataclass
class Texture:
    """What ``colorize(..., texture=DIR)`` wrote (``pf_colorize_texture_write``): the folder's
    files and the build's figures (texture.json has them too).

    Attributes:
        folder: the texture folder; ``obj``, ``glb``: its ``model.obj`` and ``model.glb``.
        texel_size: scan units per texel.
        atlas_sizes: ``(width, height)`` of each atlas ``model_<k>.png``.
        fill_ratio: fraction of the atlases' texels inside charts.
        chart_count, chart_texels: the charts and the texels inside them.
        worst_stretch: the worst ratio of a chart's texel spacing on the surface to the texel size.
        unseen_texels: chart texels no photo saw (filled from their neighbours).
        faces, vertices: the textured mesh's (the scan's, or its simplification's).
    """

    folder: str
    obj: str
    glb: str
    texel_size: float
    atlas_sizes: List["tuple[int, int]"]
    fill_ratio: float
    chart_count: int
    chart_texels: int
    worst_stretch: float
    unseen_texels: int
    faces: int
    vertices: int

    @property
    def atlas_count(self) -> int:
        return len(self.atlas_sizes)


def _write_texture(
    mesh: Mesh, cams: CameraSet, photos: Any, masks: Any, p: pf_projection_params, folder: Any, depth: int,
    simplify: Optional[int], texel_size: Optional[float], max_texture_size: int, metres_per_unit: float,
) -> "tuple[Texture, np.ndarray, np.ndarray, np.ndarray, np.ndarray]":
    """Colours ``mesh`` and writes its texture folder in one engine call
    (``pf_colorize_texture_write_colors``): the texture and the vertex colours (rgb, weight sum,
    photo count, displacement per vertex) come from the same colouring."""
    if mesh.faces is None or len(mesh.faces) == 0:
        raise InvalidArgumentError("`texture`: the scan has no faces; a texture atlas needs a triangle mesh")
    if photos is not None and not isinstance(photos, (str, os.PathLike)):
        raise InvalidArgumentError("`texture` needs the photos as files: `photos` None (as the cameras name them) or a folder")
    if masks is not None and not isinstance(masks, (str, os.PathLike)):
        raise InvalidArgumentError("`texture` takes `masks` as a folder (or None)")
    t = lib.pf_texture_params_default()
    t.simplify_faces = int(simplify or 0)
    t.texel_size = float(texel_size or 0.0)
    t.max_texture_size = int(max_texture_size)
    t.metres_per_unit = float(metres_per_unit)
    t.depth16 = depth == 16
    result = pf_texture_result()
    h = _handle_of(mesh)
    folder = os.fsdecode(folder)
    n = len(mesh.vertices)
    rgb = np.empty((n, 3), dtype=np.float32)
    weight = np.empty(n, dtype=np.float32)
    n_photos = np.empty(n, dtype=np.uint16)
    disp = np.empty(n, dtype=np.float32)
    written = ctypes.c_size_t()
    check(
        lib.pf_colorize_texture_write_colors(
            h._handle,
            cams._handle,
            as_path(photos, "photos") if photos is not None else None,
            as_path(masks, "masks") if masks is not None else None,
            ctypes.byref(p),
            ctypes.byref(t),
            as_path(folder, "texture"),
            ctypes.byref(result),
            rgb.ctypes.data,
            rgb.size,
            weight.ctypes.data,
            n_photos.ctypes.data,
            disp.ctypes.data,
            ctypes.byref(written),
        )
    )
    n = result.atlas_count
    sizes = np.zeros(2 * n, dtype=np.uint32)
    written = ctypes.c_size_t()
    check(lib.pf_texture_dir_atlas_sizes(as_path(folder, "texture"), sizes.ctypes.data, n, ctypes.byref(written)))
    return Texture(
        folder=folder,
        obj=os.path.join(folder, "model.obj"),
        glb=os.path.join(folder, "model.glb"),
        texel_size=result.texel_size,
        atlas_sizes=[(int(sizes[2 * k]), int(sizes[2 * k + 1])) for k in range(n)],
        fill_ratio=result.fill_ratio,
        chart_count=int(result.chart_count),
        chart_texels=int(result.chart_texels),
        worst_stretch=result.worst_stretch,
        unseen_texels=int(result.unseen_texels),
        faces=int(result.faces),
        vertices=int(result.vertices),
    ), rgb, weight, n_photos, disp


def projection_defaults() -> pf_projection_params:
    """The library's default projection parameters (``pf_projection_params_default``)."""
    return lib.pf_projection_params_default()


def quantize(colors: np.ndarray, n_photos: np.ndarray, depth: int = 8) -> np.ndarray:
    """0..1 float32 colours as 8- or 16-bit integers exactly as the library's PLY writer
    rounds them (clamp, scale in float32, round half away from zero; 0 where unseen)."""
    full = np.float32(255.0 if depth == 8 else 65535.0)
    t = np.clip(colors.astype(np.float32, copy=False), np.float32(0), np.float32(1)) * full
    r = np.floor(t)
    r += (t - r) >= np.float32(0.5)
    r[n_photos == 0] = 0
    return r.astype(np.uint8 if depth == 8 else np.uint16)


class _PhotoSet:
    def __init__(self) -> None:
        self._handle: Optional[ctypes.c_void_p] = ctypes.c_void_p()
        check(lib.pf_photo_set_new(ctypes.byref(self._handle)))

    def __del__(self) -> None:
        h = getattr(self, "_handle", None)
        if h is not None and h.value:
            lib.pf_photo_set_free(h)
            self._handle = None

    def __len__(self) -> int:
        return int(lib.pf_photo_set_len(self._handle))


def _image_view(arr: np.ndarray, bgr: bool, name: str) -> "tuple[pf_image_view, np.ndarray]":
    """A ``pf_image_view`` of an (H, W, 3|4) uint8 or (H, W, 3) uint16 array, and the array it
    borrows. Rows with packed pixels pass as they are (any row stride); other layouts, BGR
    uint16 (the ABI has RGB16 only) and grey (H, W) photos are copied once."""
    if not isinstance(arr, np.ndarray):
        raise InvalidArgumentError(f"`{name}` must be a path or a numpy array, not {type(arr).__name__}")
    if arr.dtype not in (np.uint8, np.uint16):
        raise InvalidArgumentError(f"`{name}` must be uint8 or uint16, not {arr.dtype}")
    if arr.ndim == 2:
        arr = np.repeat(arr[:, :, None], 3, axis=2)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4) or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InvalidArgumentError(f"`{name}` must have shape (H, W, 3) or (H, W, 4), not {arr.shape}")
    if arr.dtype == np.uint16:
        if arr.shape[2] != 3:
            raise InvalidArgumentError(f"`{name}`: 16-bit photos must have 3 channels (pass the mask in `masks`)")
        if bgr:
            arr = arr[:, :, ::-1]
        fmt = PIXEL_RGB16
    else:
        fmt = {(3, False): PIXEL_RGB8, (3, True): PIXEL_BGR8, (4, False): PIXEL_RGBA8, (4, True): PIXEL_BGRA8}[
            (arr.shape[2], bool(bgr))
        ]
    item = arr.dtype.itemsize
    c = arr.shape[2]
    packed = arr.strides[2] == item and arr.strides[1] == c * item and arr.strides[0] >= arr.shape[1] * c * item
    if not packed or not arr.dtype.isnative:
        arr = np.ascontiguousarray(arr, dtype=arr.dtype.newbyteorder("="))
    view = pf_image_view(arr.ctypes.data, arr.shape[1], arr.shape[0], arr.strides[0], fmt)
    return view, arr


def _mask_bytes(mask: np.ndarray, name: str) -> np.ndarray:
    """A mask array as one byte per pixel (white = object at >= 128): bool, uint8 as it is,
    uint16 to the nearest byte's rule (>= 32768 is object), float 0..1 scaled."""
    if not isinstance(mask, np.ndarray):
        raise InvalidArgumentError(f"`{name}` must be a path, a numpy array or None, not {type(mask).__name__}")
    if mask.ndim == 3 and mask.shape[2] == 1:
        mask = mask[:, :, 0]
    if mask.ndim != 2:
        raise InvalidArgumentError(f"`{name}` must have shape (H, W), not {mask.shape}")
    if mask.dtype == np.bool_:
        mask = mask.astype(np.uint8) * 255
    elif mask.dtype == np.uint16:
        mask = (mask >> 8).astype(np.uint8)
    elif mask.dtype.kind == "f":
        if not np.isfinite(mask).all():
            raise InvalidArgumentError(f"`{name}` has non-finite values")
        mask = np.round(np.clip(mask, 0.0, 1.0) * 255.0).astype(np.uint8)
    elif mask.dtype != np.uint8:
        raise InvalidArgumentError(f"`{name}` must be bool, uint8, uint16 or float, not {mask.dtype}")
    if mask.strides[1] != 1 or mask.strides[0] < mask.shape[1]:
        mask = np.ascontiguousarray(mask)
    return mask


def _mask_for_photo(masks: Any, i: int, photo_path: Optional[str]) -> Any:
    """Mask ``i``: from a list, or from a folder by the photo's file stem (as ``--masks``)."""
    if masks is None:
        return None
    if isinstance(masks, (str, os.PathLike)):
        folder = os.fsdecode(masks)
        if not os.path.isdir(folder):
            raise PhotofuseIOError(f"`masks`: {folder} is not a folder")
        if photo_path is None:
            raise InvalidArgumentError("`masks` as a folder needs photos given as paths (masks match by file stem)")
        stem = os.path.splitext(os.path.basename(photo_path))[0]
        hits = sorted(os.path.join(folder, f) for f in os.listdir(folder) if os.path.splitext(f)[0] == stem)
        if not hits:
            raise ParseError(f"{folder}: no mask for photo {photo_path} (expected a file named {stem}.*)")
        return hits[0]
    return masks[i]


def colorize(
    vertices: Any,
    faces: Any = None,
    normals: Any = None,
    *,
    cameras: Union[CameraSet, str, "os.PathLike[str]"],
    photos: Union[None, str, "os.PathLike[str]", Sequence[PhotoLike]] = None,
    masks: Union[None, str, "os.PathLike[str]", Sequence[Optional[PhotoLike]]] = None,
    correction: str = "consensus",
    bgr: bool = False,
    transform: Any = None,
    best: int = 0,
    block: int = 0,
    search: float = 0.0,
    correction_photos: int = 0,
    depth: int = 8,
    progress: Optional[Progress] = None,
    texture: Union[None, str, "os.PathLike[str]"] = None,
    simplify: Optional[int] = None,
    texel_size: Optional[float] = None,
    max_texture_size: int = 8192,
    metres_per_unit: float = 1.0,
    **params: Any,
) -> Colorization:
    """Colours a mesh or cloud from photos (``pf_project_colors``): per-photo depth buffers,
    masked weighted blending, then the local error correction. With ``texture=DIR`` the
    vertices and the texture atlas are coloured by one engine call
    (``pf_colorize_texture_write_colors``, as ``photofuse colorize --texture``).

    Args:
        vertices: the scan: (N, 3) float32/float64 points in the cameras' world frame (after
            ``transform``); or a PLY file (str or PathLike, read by :func:`read_ply`) or a
            :class:`Mesh`, whose faces and normals are then used exactly as ``photofuse
            colorize`` uses them, so the colours equal the CLI's bit for bit: a mesh's normals
            are computed from its faces (area-weighted; normals stored in the file are
            ignored), a cloud's are the file's, else estimated from neighbours.
        faces: (F, 3) integer vertex indices for a mesh, None for a cloud (not with a scan
            given as a path or a Mesh).
        normals: (N, 3) normals, used as given (not normalised, not reoriented); or None: for
            a mesh computed from the faces (area-weighted), for a cloud estimated from the 16
            nearest neighbours (without a sign, so the angle weight is two-sided), as the CLI
            does. Passing a mesh file's own normals with its faces therefore gives other
            colours than the CLI's wherever they differ from the summed face normals.
        cameras: a :class:`CameraSet` or a camera file to load.
        photos: one photo per camera, in camera order: paths (PNG, JPEG, TIFF, 8 or 16 bit; an
            alpha channel is the mask), or (H, W, 3) uint8/uint16 arrays ((H, W, 4) uint8: alpha
            is the mask); a folder (each camera's image file name in it, as ``--images``); or
            None: the images the camera file names, relative to it.
        masks: None; a folder (matched by the photo's file stem, as ``--masks``); or one entry
            per photo: a path, an (H, W) bool/uint8/uint16/float array (white = object), or None.
        correction: ``"consensus"`` (default, as ``photofuse colorize``), ``"paper"`` or ``"off"``.
        bgr: photo arrays are in OpenCV's B, G, R order.
        transform: moves the cameras first (a :class:`Registration`, :class:`Similarity` or
            4 x 4 matrix, ``scan_from_cameras``; as ``--transform``).
        best: blend only each point's best K photos (0: all; ``--best``).
        block, search, correction_photos: the correction's block side, search radius and photos
            per point (0: follow the photos' resolution; ``--block``, ``--search``,
            ``--correction-photos``).
        depth: 8 or 16, the bit depth of ``colors``.
        progress: called as ``progress(stage, done, total)``: ``"project"`` (0, 1) before the
            projection, then from inside it ``"photos"`` as the k-th of the n photos is reached
            (a photo file is decoded only then; ``"photos (second pass)"`` when the correction
            leaves out a photo of a wrong pose and projects again), and ``"project"`` (1, 1)
            after. It runs on the library's worker threads, one call at a time; an exception it
            raises cancels the projection and is raised from here. Stages are also logged on
            the ``"photofuse"`` logger.
        **params: any other field of ``pf_projection_params`` by name.

    Raises:
        InvalidArgumentError: wrong shapes, dtypes, counts or values (the message names the
            argument); NonFiniteInputError for NaN coordinates.
        PhotofuseIOError, ParseError: a missing, truncated or undecodable scan, photo or mask
            (the message names the file), or a photo whose size is not its camera's.
    """
    if isinstance(vertices, (str, bytes, os.PathLike, Mesh)):
        if faces is not None or normals is not None:
            raise InvalidArgumentError(
                "`faces` and `normals` come from the scan when `vertices` is a PLY path or a Mesh; "
                "pass arrays to choose them"
            )
        scan = vertices if isinstance(vertices, Mesh) else read_ply(vertices)
        # As `photofuse colorize` chooses them (src/colorize.rs, scan_normals): with faces the
        # library computes the mesh's normals (None here), else the file's, else it estimates.
        vertices, faces = scan.vertices, scan.faces
        normals = scan.normals if scan.faces is None or len(scan.faces) == 0 else None
    if depth not in (8, 16):
        raise InvalidArgumentError(f"`depth` must be 8 or 16, not {depth!r}")
    if correction not in CORRECTION_MODES:
        raise InvalidArgumentError(f"`correction` must be 'consensus', 'paper' or 'off', not {correction!r}")
    cams = cameras if isinstance(cameras, CameraSet) else CameraSet.load(cameras)
    if transform is not None:
        cams = cams.transformed(transform)
    n_cams = len(cams)
    point_view, point_keep = as_points(vertices, "vertices")
    n = point_view.count

    face_arr = _faces_array(faces, n)
    normal_view = None
    normal_keep = None
    if normals is not None:
        normal_view, normal_keep = as_points(normals, "normals")
        if normal_view.count != n:
            raise InvalidArgumentError(f"`normals`: {normal_view.count} normals for {n} vertices")

    p = lib.pf_projection_params_default()
    p.correction_mode = CORRECTION_MODES[correction]
    p.best_k = int(best)
    p.correction_block_px = int(block)
    p.correction_search_px = float(search)
    p.correction_max_photos = int(correction_photos)
    for name, value in params.items():
        if name not in _PARAM_NAMES:
            raise InvalidArgumentError(f"colorize() got an unknown parameter `{name}`")
        setattr(p, name, value)

    if texture is None and (simplify is not None or texel_size is not None or max_texture_size != 8192):
        raise InvalidArgumentError("`simplify`, `texel_size` and `max_texture_size` need `texture=DIR`")
    if texture is not None:
        # One engine call colours the vertices and the texels (the texels with the vertices' fit).
        if progress is not None:
            progress("project", 0, 1)
        scan = Mesh(vertices=np.asarray(vertices, dtype=np.float64), faces=face_arr, normals=normals)
        tex, rgb, weight, n_photos, disp = _write_texture(
            scan, cams, photos, masks, p, texture, depth, simplify, texel_size, max_texture_size, metres_per_unit)
        if progress is not None:
            progress("project", 1, 1)
        log.info("texture: %d atlas(es), %d charts, in %s", tex.atlas_count, tex.chart_count, tex.folder)
        return _colorization(correction, rgb, weight, n_photos, disp, depth, tex)

    # Photos, in camera order.
    if photos is None:
        photo_list: List[Any] = cams.resolved_image_paths()
    elif isinstance(photos, (str, os.PathLike)):
        folder = os.fsdecode(photos)
        if not os.path.isdir(folder):
            raise PhotofuseIOError(f"`photos`: {folder} is not a folder")
        photo_list = [os.path.join(folder, os.path.basename(name)) for name in cams.image_paths]
    elif isinstance(photos, np.ndarray):
        raise InvalidArgumentError("`photos` must be a list of photos (one per camera), not one array")
    else:
        photo_list = list(photos)
    if len(photo_list) != n_cams:
        raise InvalidArgumentError(f"`photos`: {len(photo_list)} photos for {n_cams} cameras")
    if masks is not None and not isinstance(masks, (str, os.PathLike)):
        masks = list(masks)
        if len(masks) != n_cams:
            raise InvalidArgumentError(f"`masks`: {len(masks)} masks for {n_cams} cameras")

    photo_set = _PhotoSet()
    for i, photo in enumerate(photo_list):
        path = None
        if isinstance(photo, (str, bytes, os.PathLike)):
            path = os.fsdecode(photo)
            check(lib.pf_photo_set_add_file(photo_set._handle, cams._handle, i, as_path(photo, f"photos[{i}]")))
        else:
            view, keep = _image_view(photo, bgr, f"photos[{i}]")
            check(lib.pf_photo_set_add_image(photo_set._handle, cams._handle, i, ctypes.byref(view)))
            del keep
        mask = _mask_for_photo(masks, i, path)
        if mask is not None:
            if isinstance(mask, (str, bytes, os.PathLike)):
                check(lib.pf_photo_set_set_mask_file(photo_set._handle, i, as_path(mask, f"masks[{i}]")))
            else:
                m = _mask_bytes(mask, f"masks[{i}]")
                check(lib.pf_photo_set_set_mask(photo_set._handle, i, m.ctypes.data, m.shape[1], m.shape[0], m.strides[0]))
        log.debug("photo %d/%d added", i + 1, n_cams)

    rgb = np.empty((n, 3), dtype=np.float32)
    weight = np.empty(n, dtype=np.float32)
    n_photos = np.empty(n, dtype=np.uint16)
    disp = np.empty(n, dtype=np.float32)
    written = ctypes.c_size_t()
    if progress is not None:
        progress("project", 0, 1)
    log.info("projecting %d photos onto %d points (correction %s)", n_cams, n, correction)
    # The library calls back from its worker threads; ctypes takes the GIL for each call. An
    # exception there cancels the projection (a non-zero answer) and is raised once it returns.
    raised: List[BaseException] = []

    def on_progress(_user: Any, stage: bytes, done: int, total: int) -> int:
        name = stage.decode("utf-8", "replace")
        log.debug("%s %d/%d", name, done, total)
        if progress is None:
            return 0
        try:
            progress(name, done, total)
            return 0
        except BaseException as e:  # noqa: BLE001 - handed back to the caller below
            raised.append(e)
            return 1

    callback = pf_progress_fn(on_progress)
    status = lib.pf_project_colors_with_progress(
        ctypes.byref(point_view),
        ctypes.byref(normal_view) if normal_view is not None else None,
        face_arr.ctypes.data if face_arr is not None and face_arr.size else None,
        0 if face_arr is None else face_arr.shape[0],
        photo_set._handle,
        ctypes.byref(p),
        rgb.ctypes.data if n else None,
        rgb.size,
        weight.ctypes.data if n else None,
        n_photos.ctypes.data if n else None,
        disp.ctypes.data if n else None,
        ctypes.byref(written),
        callback,
        None,
        )
    if raised:
        raise raised[0]
    check(status)
    del point_keep, normal_keep, callback
    if progress is not None:
        progress("project", 1, 1)
    return _colorization(correction, rgb, weight, n_photos, disp, depth, None)


def _colorization(
    correction: str, rgb: np.ndarray, weight: np.ndarray, n_photos: np.ndarray, disp: np.ndarray, depth: int,
    tex: "Optional[Texture]",
) -> Colorization:
    seen = n_photos > 0
    mean = float(disp[seen].astype(np.float64).sum() / seen.sum()) if seen.any() and correction != "off" else 0.0
    summary = CorrectionSummary(
        mode=correction,
        mean_displacement_px=mean,
        max_displacement_px=float(disp[seen].max()) if seen.any() else 0.0,
    )
    log.info("coloured %d of %d points", int(seen.sum()), len(n_photos))
    return Colorization(
        texture=tex,
        colors=quantize(rgb, n_photos, depth),
        colors_float=rgb,
        weight_sum=weight,
        n_photos=n_photos,
        displacement_px=disp,
        correction=summary,
    )
