"""Seeded scenes made in the tests, small PLY / COLMAP writers and readers, and the CLI."""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


#: The command that builds the CLI the tests compare with, run from the repository root.
BUILD_CLI = ["cargo", "build", "--release"]


def cli_path() -> Path:
    p = Path(os.environ.get("PHOTOFUSE_CLI", REPO / "target" / "release" / "photofuse"))
    return p


def _build_cli() -> "str | None":
    """Builds the CLI of this checkout with `cargo build --release` (minutes on a fresh
    checkout); None on success, else why it could not."""
    if os.environ.get("PHOTOFUSE_CLI"):
        return "PHOTOFUSE_CLI names it, so it is not built here"
    if shutil.which(BUILD_CLI[0]) is None:
        return "cargo is not on PATH"
    if not (REPO / "Cargo.toml").is_file():
        return f"{REPO} is not the repository root (no Cargo.toml)"
    print(f"\nphotofuse tests: building the CLI ({' '.join(BUILD_CLI)} in {REPO}) ...", file=sys.__stderr__, flush=True)
    r = subprocess.run(BUILD_CLI, cwd=REPO, capture_output=True, text=True)
    if r.returncode != 0:
        return f"`{' '.join(BUILD_CLI)}` failed:\n{r.stderr[-3000:]}"
    return None


@pytest.fixture(scope="session")
def cli():
    """Runs the photofuse CLI of this checkout; its stdout. A missing CLI is built once per
    session (`cargo build --release` from the repository root); where that cannot be done the
    tests that need it skip (fail under CI) saying the command that un-skips them."""
    exe = cli_path()
    if not exe.is_file():
        why = _build_cli()
        if why is not None or not exe.is_file():
            how = ("set PHOTOFUSE_CLI to an existing photofuse binary" if os.environ.get("PHOTOFUSE_CLI")
                   else f"run `cd {REPO} && {' '.join(BUILD_CLI)}`")
            message = f"the CLI {exe} is missing ({why or 'the build did not make it'}); {how} to run these tests"
            if os.environ.get("CI"):
                pytest.fail(message)
            pytest.skip(message)

    def run(*args: str) -> str:
        r = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True)
        assert r.returncode == 0, f"photofuse {' '.join(map(str, args))} failed:\n{r.stderr}"
        return r.stdout

    return run


# --- PLY --------------------------------------------------------------------------------------

def write_ply(path, vertices, faces=None, normals=None):
    """Binary little-endian PLY: float or double x, y, z as the array's dtype; optional normals
    and triangles."""
    v = np.asarray(vertices)
    t = "double" if v.dtype == np.float64 else "float"
    props = [("x", t), ("y", t), ("z", t)]
    if normals is not None:
        props += [("nx", "float"), ("ny", "float"), ("nz", "float")]
    with open(path, "wb") as f:
        head = ["ply", "format binary_little_endian 1.0", f"element vertex {len(v)}"]
        head += [f"property {ty} {name}" for name, ty in props]
        if faces is not None:
            head += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
        head.append("end_header")
        f.write(("\n".join(head) + "\n").encode())
        dt = [(name, "<f8" if ty == "double" else "<f4") for name, ty in props]
        rec = np.empty(len(v), dtype=dt)
        rec["x"], rec["y"], rec["z"] = v[:, 0], v[:, 1], v[:, 2]
        if normals is not None:
            n = np.asarray(normals, dtype=np.float32)
            rec["nx"], rec["ny"], rec["nz"] = n[:, 0], n[:, 1], n[:, 2]
        f.write(rec.tobytes())
        if faces is not None:
            fr = np.empty(len(faces), dtype=[("n", "u1"), ("i", "<i4", 3)])
            fr["n"] = 3
            fr["i"] = np.asarray(faces, dtype=np.int32)
            f.write(fr.tobytes())


_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def read_ply_vertices(path) -> np.ndarray:
    """The vertex element of a binary little-endian PLY as a structured array."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    lines = data[:end].decode().splitlines()
    assert "format binary_little_endian 1.0" in lines, lines[:3]
    props, count, current = [], None, None
    for line in lines:
        w = line.split()
        if w[0] == "element":
            current = w[1]
            if current == "vertex":
                count = int(w[2])
        elif w[0] == "property" and current == "vertex":
            assert w[1] != "list"
            props.append((w[2], "<" + _PLY_TYPES[w[1]]))
    return np.frombuffer(data, dtype=np.dtype(props), count=count, offset=end)


# --- COLMAP text models -----------------------------------------------------------------------

def rotation_to_quaternion(r: np.ndarray) -> np.ndarray:
    """w, x, y, z of a rotation matrix (Shepperd's method)."""
    m = r
    tr = np.trace(m)
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def look_at(centre, target, up=(0.0, 1.0, 0.0)):
    """camera_from_world (R, t) of a camera at `centre` looking at `target` (X right, Y down)."""
    c, t_, up = (np.asarray(v, dtype=np.float64) for v in (centre, target, up))
    z = t_ - c
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = np.stack([x, y, z])
    return r, -r @ c


def write_colmap(folder, cams, points=None):
    """A COLMAP text model: `cams` = list of dicts name, width, height, f, R, t (PINHOLE,
    centred principal point); optional SfM points (N, 3)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "cameras.txt", "w") as f:
        for i, c in enumerate(cams, 1):
            f.write(f"{i} PINHOLE {c['width']} {c['height']} {c['f']!r} {c['f']!r} "
                    f"{c['width'] / 2!r} {c['height'] / 2!r}\n")
    with open(folder / "images.txt", "w") as f:
        for i, c in enumerate(cams, 1):
            q = rotation_to_quaternion(np.asarray(c["R"]))
            t = np.asarray(c["t"])
            f.write(f"{i} {' '.join(repr(float(v)) for v in q)} {' '.join(repr(float(v)) for v in t)} {i} {c['name']}\n\n")
    with open(folder / "points3D.txt", "w") as f:
        for i, p in enumerate(points if points is not None else [], 1):
            f.write(f"{i} {p[0]!r} {p[1]!r} {p[2]!r} 128 128 128 0.5\n")


# --- Scenes -----------------------------------------------------------------------------------

def albedo(x, y):
    """A smooth colour field over the plane z = 0 (values 0.1..0.9)."""
    r = 0.5 + 0.35 * np.sin(3.0 * x + 0.5)
    g = 0.5 + 0.35 * np.cos(2.5 * y - 0.3)
    b = 0.5 + 0.3 * np.sin(2.0 * (x + y))
    return np.stack([r, g, b], axis=-1)


def plane_mesh(n=61, half=1.0):
    s = np.linspace(-half, half, n)
    xx, yy = np.meshgrid(s, s)
    v = np.stack([xx.ravel(), yy.ravel(), np.zeros(n * n)], axis=1)
    faces = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            faces += [[a, a + 1, a + n + 1], [a, a + n + 1, a + n]]
    return v, np.array(faces, dtype=np.int64)


def render_plane(R, t, f, w, h, depth=8, background=(0.0, 0.0, 0.0)):
    """The photo a pinhole camera takes of the albedo plane z = 0 over [-1, 1]^2: each pixel
    centre's ray meets the plane, its colour is the albedo there (quantised to `depth` bits)."""
    jj, ii = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    rays_cam = np.stack([(jj - w / 2) / f, (ii - h / 2) / f, np.ones_like(jj)], axis=-1)
    rays = rays_cam @ R  # world directions: R^T d
    centre = -R.T @ t
    s = -centre[2] / rays[..., 2]
    x = centre[0] + s * rays[..., 0]
    y = centre[1] + s * rays[..., 1]
    col = albedo(x, y)
    outside = (np.abs(x) > 1.0) | (np.abs(y) > 1.0) | (s <= 0)
    col[outside] = background
    full = 255.0 if depth == 8 else 65535.0
    return np.round(col * full).astype(np.uint8 if depth == 8 else np.uint16)


def write_png(path, arr):
    """An 8- or 16-bit RGB (or grey) PNG with zlib only."""
    import zlib

    arr = np.ascontiguousarray(arr)
    h, w = arr.shape[:2]
    ch = 1 if arr.ndim == 2 else arr.shape[2]
    bits = 16 if arr.dtype == np.uint16 else 8
    colour = {1: 0, 3: 2, 4: 6}[ch]
    raw = arr.astype(">u2").tobytes() if bits == 16 else arr.tobytes()
    stride = w * ch * bits // 8
    rows = b"".join(b"\x00" + raw[y * stride:(y + 1) * stride] for y in range(h))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, bits, colour, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(rows, 6)) + chunk(b"IEND", b"")
    Path(path).write_bytes(png)


def make_plane_scene(folder, n_cams=3, w=160, h=120, f=150.0, depth=8, masks=False):
    folder = Path(folder)
    (folder / "photos").mkdir(parents=True, exist_ok=True)
    centres = [(0.0, 0.0, 3.0), (1.2, 0.4, 2.7), (-0.9, -1.0, 2.6), (0.3, 1.3, 2.8)][:n_cams]
    cams, arrays, paths, mask_arrays = [], [], [], []
    for k, c in enumerate(centres):
        R, t = look_at(c, (0.0, 0.0, 0.0))
        name = f"view{k:02d}.png"
        img = render_plane(R, t, f, w, h, depth)
        cams.append(dict(name=name, width=w, height=h, f=f, R=R, t=t))
        arrays.append(img)
        p = folder / "photos" / name
        write_png(p, img)
        paths.append(str(p))
        if masks:
            m = np.full((h, w), 255, dtype=np.uint8)
            m[:, : w // 3] = 0  # the left third of every photo is not the object
            mask_arrays.append(m)
            (folder / "masks").mkdir(exist_ok=True)
            write_png(folder / "masks" / name, m)
    write_colmap(folder / "model", cams)
    return dict(model=str(folder / "model"), paths=paths, arrays=arrays, cams=cams, masks=mask_arrays,
                photos=str(folder / "photos"), mask_dir=str(folder / "masks"))


def asymmetric_cloud(rng, n):
    """Points on an ellipsoid (radii 3, 2, 1.2) with a bump on one side: no symmetry left."""
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = d * np.array([3.0, 2.0, 1.2])
    bump = np.exp(-np.sum((d - np.array([0.6, 0.6, 0.5])) ** 2, axis=1) / 0.05)
    return p * (1.0 + 0.25 * bump)[:, None]


def random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def rotation_angle_deg(a, b):
    c = (np.trace(a.T @ b) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def short_decimals(s):
    """The similarity with 12-decimal values: the CLI's JSON reader parses numbers of up to 15
    significant digits exactly, so the CLI and Python start from the same bits."""
    import photofuse as pf

    r = np.round(s.rotation, 12)
    return pf.Similarity(round(s.scale, 12), r, np.round(s.translation, 12))


def write_transform_json(path, s):
    Path(path).write_text(json.dumps({
        "scale": float(s.scale),
        "rotation": [[float(v) for v in row] for row in s.rotation],
        "translation": [float(v) for v in s.translation],
    }))


def read_transform_json(path):
    return json.loads(Path(path).read_text())


@pytest.fixture
def rng():
    return np.random.default_rng(20240613)
