#!/usr/bin/env python3
"""Issue 13 part 5 at full size: photofuse from Python against the CLI's own in-process time on
the FZ36147-scale colouring and the 1.9M / 200k registration, side by side in one run, and
Open3D's scale ICP on the same arrays.

    python3 python/bench/bench_python_big.py --reg-dir /tmp/bench1 --fz-dir /tmp/pf_scale_tex \
        [--reg-repeats 3] [--color-repeats 1] [--no-open3d] [--only reg|color]

Registration scene: `photofuse demo --quiet --out DIR --seed 5 --target-points 1900000
--source-points 200000` (scan.ply, sfm.ply, truth.json). The start (DIR/start.json) is the one
`benches/compare_registration.py` writes (the truth disturbed by 10 degrees about a seeded axis
and 5 % of scale, about the source centroid), written here the same way, so all three tools start
from the same pose, photofuse without its coarse search. CLI: the time `photofuse register`
prints (around the registration call, clouds loaded); Python: wall time of photofuse.register()
on the numpy arrays (read once, outside the timing). Open3D: registration_icp,
TransformationEstimationPointToPoint(with_scaling=True), 50 iterations, max distance 5 % of the
target's diagonal, on the same arrays.

Colouring scene: `tests/projection_scale.rs` `generate_textured` (scan.ply, sparse/, photos/,
masks/), consensus correction. CLI: `photofuse colorize --masks ...` and the times it prints;
Python: wall time of photofuse.colorize(vertices, faces, cameras=sparse, photos=photos/,
masks=masks/) (decodes the photos, projects, corrects, quantises; no PLY read or written: the
PLY is read once with numpy, timed separately).

Memory: the CLI's peak RSS from `/usr/bin/time -f %M`; Python's from getrusage(RUSAGE_SELF)
after each step (a running maximum over the process: the registration runs first, so the value
after the colouring is the colouring's peak whenever it is the larger).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent

import photofuse as pf  # noqa: E402

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def read_ply(path):
    """(vertices (N, 3), faces (F, 3) or None) of a binary little-endian PLY whose faces are all
    triangles (`property list uchar int|uint vertex_indices`)."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    lines = data[:end].decode().splitlines()
    assert "format binary_little_endian 1.0" in lines, lines[:3]
    elems = []
    for line in lines:
        w = line.split()
        if not w:
            continue
        if w[0] == "element":
            elems.append((w[1], int(w[2]), []))
        elif w[0] == "property":
            if w[1] == "list":
                elems[-1][2].append((w[4], "list", "<" + _PLY_TYPES[w[2]], "<" + _PLY_TYPES[w[3]]))
            else:
                elems[-1][2].append((w[2], "<" + _PLY_TYPES[w[1]]))
    off, verts, faces = end, None, None
    for name, count, props in elems:
        if any(len(p) == 4 for p in props):
            assert len(props) == 1, props
            _, _, tn, ti = props[0]
            dt = np.dtype([("n", tn), ("i", ti, 3)])
            rec = np.frombuffer(data, dtype=dt, count=count, offset=off)
            assert (rec["n"] == 3).all(), "only triangles"
            if name == "face":
                faces = rec["i"].astype(np.int32, copy=False)
            off += dt.itemsize * count
        else:
            dt = np.dtype(props)
            rec = np.frombuffer(data, dtype=dt, count=count, offset=off)
            if name == "vertex":
                t = np.dtype(props[0][1])
                verts = np.empty((count, 3), dtype=t)
                verts[:, 0], verts[:, 1], verts[:, 2] = rec["x"], rec["y"], rec["z"]
            off += dt.itemsize * count
    return verts, faces


def cli_exe():
    return os.environ.get("PHOTOFUSE_CLI", str(REPO / "target" / "release" / "photofuse"))


def cli_timed(*args):
    """Runs the CLI under /usr/bin/time; returns (stdout + stderr, peak RSS in KB, wall s)."""
    with tempfile.NamedTemporaryFile("r", suffix=".time") as tf:
        t0 = time.perf_counter()
        r = subprocess.run(["/usr/bin/time", "-f", "%M", "-o", tf.name, cli_exe(), *map(str, args)],
                           capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if r.returncode != 0:
            raise SystemExit(f"CLI failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
        kb = int(Path(tf.name).read_text().strip().splitlines()[-1])
    return r.stdout + r.stderr, kb, wall


def maxrss_kb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def uptime():
    return Path("/proc/loadavg").read_text().split()[:3]


def load_json(path):
    d = json.loads(Path(path).read_text())
    return float(d["scale"]), np.array(d["rotation"], float), np.array(d["translation"], float)


def errors(est, truth, centroid, diag):
    (s1, r1, t1), (s0, r0, t0) = est, truth
    d = r1 @ r0.T
    angle = np.degrees(np.arccos(np.clip((np.trace(d) - 1) / 2, -1, 1)))
    p1 = s1 * r1 @ centroid + t1
    p0 = s0 * r0 @ centroid + t0
    return angle, 100 * abs(s1 / s0 - 1), 100 * np.linalg.norm(p1 - p0) / diag


def axis_angle(axis, angle):
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def write_start(d, source, target):
    """DIR/start.json exactly as benches/compare_registration.py writes it (same seed, 10 deg,
    5 % scale, about the source centroid)."""
    centroid = source.mean(axis=0)
    truth = load_json(d / "truth.json")
    rng = np.random.default_rng(12345)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    dist_r = axis_angle(axis, np.radians(10.0))
    s0, r0, t0 = truth
    c_t = s0 * r0 @ centroid + t0
    start_s, start_r = s0 * 1.05, dist_r @ r0
    start = (start_s, start_r, c_t - start_s * start_r @ centroid)
    (d / "start.json").write_text(json.dumps({"maps": "target_from_source", "scale": start_s,
                                              "rotation": start_r.tolist(), "translation": start[2].tolist()},
                                             indent=2))
    return start, truth


def bench_registration(d, repeats, open3d):
    t0 = time.perf_counter()
    source, _ = read_ply(d / "sfm.ply")
    target, _ = read_ply(d / "scan.ply")
    print(f"registration: source {len(source)} points ({source.dtype}), target {len(target)} "
          f"({target.dtype}); PLYs read by numpy in {time.perf_counter() - t0:.2f} s", flush=True)
    start, truth = write_start(d, source, target)
    centroid = source.mean(axis=0)
    diag = float(np.linalg.norm(target.max(0) - target.min(0)))
    print(f"  load average before: {uptime()}", flush=True)
    for k in range(repeats):
        out, kb, wall = cli_timed("register", "--source", d / "sfm.ply", "--target", d / "scan.ply",
                                  "--init", d / "start.json", "--quiet", "--out-transform", d / "cli_tr.json")
        t = float(re.search(r", ([0-9.]+) s$", out.strip().splitlines()[0].strip()).group(1)) \
            if re.search(r", ([0-9.]+) s$", out.strip().splitlines()[0].strip()) else \
            float(re.findall(r"([0-9.]+) s", out)[-1])
        e = errors(load_json(d / "cli_tr.json"), truth, centroid, diag)
        print(f"  CLI register (printed)          {t:8.3f} s   process {wall:6.2f} s, peak {kb / 1024:7.0f} MiB; "
              f"rotation {e[0]:.4f} deg, scale {e[1]:.4f} %, translation {e[2]:.4f} %   [{out.strip()}]", flush=True)
    init = pf.Similarity(start[0], start[1], start[2])
    for k in range(repeats):
        t0 = time.perf_counter()
        reg = pf.register(source, target, init=init)
        t = time.perf_counter() - t0
        e = errors((reg.scale, np.asarray(reg.rotation), np.asarray(reg.translation)), truth, centroid, diag)
        print(f"  Python pf.register              {t:8.3f} s   process peak so far {maxrss_kb() / 1024:7.0f} MiB; "
              f"rotation {e[0]:.4f} deg, scale {e[1]:.4f} %, translation {e[2]:.4f} %; rmse {reg.rmse:.4e}, "
              f"{reg.iterations} iterations ({reg.stop_reason})", flush=True)
    if open3d:
        import open3d as o3d
        src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(source.astype(np.float64)))
        tgt = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target.astype(np.float64)))
        est = o3d.pipelines.registration.TransformationEstimationPointToPoint(with_scaling=True)
        crit = o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=50)
        m = np.eye(4)
        m[:3, :3] = start[0] * start[1]
        m[:3, 3] = start[2]
        t0 = time.perf_counter()
        res = o3d.pipelines.registration.registration_icp(src, tgt, 0.05 * diag, m, est, crit)
        t = time.perf_counter() - t0
        sr = np.asarray(res.transformation)[:3, :3]
        s = float(np.cbrt(np.linalg.det(sr)))
        e = errors((s, sr / s, np.asarray(res.transformation)[:3, 3]), truth, centroid, diag)
        print(f"  Open3D registration_icp (scale) {t:8.3f} s   process peak so far {maxrss_kb() / 1024:7.0f} MiB; "
              f"rotation {e[0]:.4f} deg, scale {e[1]:.4f} %, translation {e[2]:.4f} %; fitness {res.fitness:.3f}",
              flush=True)
    print(f"  load average after: {uptime()}", flush=True)


def bench_colorize(d, repeats, python_first=False):
    t0 = time.perf_counter()
    v, f = read_ply(d / "scan.ply")
    t_read = time.perf_counter() - t0
    print(f"colour projection: {len(v)} vertices ({v.dtype}), {len(f)} faces, photos {d / 'photos'}, "
          f"masks {d / 'masks'}, consensus; PLY read by numpy in {t_read:.2f} s", flush=True)
    print(f"  load average before: {uptime()}", flush=True)
    if python_first:
        colorize_python(d, v, f, repeats)
    colorize_cli(d, repeats)
    if not python_first:
        colorize_python(d, v, f, repeats)


def colorize_cli(d, repeats):
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            out, kb, wall = cli_timed("colorize", "--scan", d / "scan.ply", "--cameras", d / "sparse", "--images",
                                      d / "photos", "--masks", d / "masks", "--out", Path(tmp) / "cli.ply")
            print(f"  CLI colorize: process {wall:.2f} s, peak {kb / 1024:.0f} MiB ({kb} KB); load {uptime()}",
                  flush=True)
            for line in out.strip().splitlines():
                print(f"    | {line}")


def colorize_python(d, v, f, repeats):
    before = maxrss_kb()
    for k in range(repeats):
        marks = {}

        def progress(stage, done, total):
            marks.setdefault((stage, done, total), time.perf_counter())

        t0 = time.perf_counter()
        res = pf.colorize(v, f, cameras=d / "sparse", photos=d / "photos", masks=d / "masks", progress=progress)
        t = time.perf_counter() - t0
        photos_done = max((m for (st, _, _), m in marks.items() if st == "photos"), default=t0)
        p0, p1 = marks.get(("project", 0, 1)), marks.get(("project", 1, 1))
        if p0 and p1:
            print(f"    stages (progress callback): photos decoded and handed to the ABI by {photos_done - t0:.2f} s, "
                  f"pf_project_colors {p1 - p0:.2f} s, after it {t0 + t - p1:.2f} s", flush=True)
        c = res.correction
        print(f"  Python pf.colorize: {t:.2f} s; process peak {maxrss_kb() / 1024:.0f} MiB "
              f"({maxrss_kb()} KB; {before / 1024:.0f} MiB before the call); coloured "
              f"{int((np.asarray(res.n_photos) > 0).sum())} of {len(v)}; load {uptime()}", flush=True)
        if c is not None:
            print(f"    correction: {c}")
        del res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reg-dir", type=Path)
    ap.add_argument("--fz-dir", type=Path)
    ap.add_argument("--reg-repeats", type=int, default=3)
    ap.add_argument("--color-repeats", type=int, default=1)
    ap.add_argument("--no-open3d", action="store_true")
    ap.add_argument("--only", choices=["reg", "color"])
    ap.add_argument("--python-first", action="store_true", help="colouring: the Python call before the CLI's")
    a = ap.parse_args()
    print(f"photofuse {pf.__version__} from {pf.library_path}; CLI {cli_exe()}; numpy {np.__version__}; "
          f"python {sys.version.split()[0]}", flush=True)
    if a.reg_dir and a.only != "color":
        bench_registration(a.reg_dir, a.reg_repeats, not a.no_open3d)
    if a.fz_dir and a.only != "reg":
        bench_colorize(a.fz_dir, a.color_repeats, a.python_first)


if __name__ == "__main__":
    main()
