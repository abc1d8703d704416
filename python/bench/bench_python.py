#!/usr/bin/env python3
"""Times photofuse called from Python against the CLI's own in-process time on the same
inputs, and Open3D's scale ICP on the same arrays (registration only).

    python3 python/bench/bench_python.py [--target 200000 --source 20000] [--photos 6 --size 800x600 --grid 200]

Registration: a seeded asymmetric cloud (target) and a moved, noisy subset (source); photofuse
(Python and CLI) and Open3D all start from the same pose (the truth perturbed by 10 % in scale,
3 degrees and 2 % of the size), photofuse without the coarse search. The CLI's time is the one
it prints (around the registration call, clouds already loaded); Python's is the wall time of
photofuse.register() including the array views.

Colour projection: a seeded textured plane seen by N cameras (photos rendered here as PNG); the
CLI's time is its printed total (reading the scan, decoding photos, projecting with consensus
correction, writing the PLY); Python's is the wall time of photofuse.colorize() from the same PNG
files (decoding, projecting, quantising; no PLY written).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

import photofuse as pf  # noqa: E402
from conftest import (  # noqa: E402
    REPO, asymmetric_cloud, make_plane_scene, plane_mesh, random_rotation, rotation_angle_deg, write_ply,
)


def cli(*args):
    exe = os.environ.get("PHOTOFUSE_CLI", str(REPO / "target" / "release" / "photofuse"))
    r = subprocess.run([exe, *map(str, args)], capture_output=True, text=True, check=True)
    return r.stdout


def best_of(n, fn):
    times, out = [], None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def bench_registration(n_target, n_source, repeats, d):
    rng = np.random.default_rng(11)
    target = asymmetric_cloud(rng, n_target)
    truth = pf.Similarity(3.2, random_rotation(rng), np.array([1.0, -2.0, 0.5]))
    part = target[rng.choice(n_target, n_source, replace=False)] + rng.normal(scale=0.003, size=(n_source, 3))
    source = truth.inverse().apply(part)
    angle = np.radians(3.0)
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    small = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    start = pf.Similarity(truth.scale * 1.1, small @ truth.rotation, truth.translation + 0.02 * 6.0)
    write_ply(d / "s.ply", source)
    write_ply(d / "t.ply", target)
    (d / "init.json").write_text('{"scale": %r, "rotation": %s, "translation": %s}' % (
        start.scale, [list(map(float, r)) for r in start.rotation], list(map(float, start.translation))))
    rows = []
    cli_times = []
    for _ in range(repeats):
        out = cli("register", "--source", d / "s.ply", "--target", d / "t.ply", "--init", d / "init.json", "--quiet",
                  "--out-transform", d / "tr.json")
        cli_times.append(float(re.search(r", ([0-9.]+) s$", out.strip()).group(1)))
    py_t, reg = best_of(repeats, lambda: pf.register(source, target, init=start))
    err = lambda s, r: (abs(s / truth.scale - 1) * 100, rotation_angle_deg(r, truth.rotation))  # noqa: E731
    rows.append(("photofuse CLI (in-process)", min(cli_times), *err(reg.scale, reg.rotation)))
    rows.append(("photofuse from Python", py_t, *err(reg.scale, reg.rotation)))
    try:
        import open3d as o3d
    except ImportError:
        rows.append(("Open3D registration_icp (with_scaling)", float("nan"), float("nan"), float("nan")))
    else:
        src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(source))
        tgt = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target))
        est = o3d.pipelines.registration.TransformationEstimationPointToPoint(with_scaling=True)
        crit = o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=50)
        dist = 0.05 * np.linalg.norm(target.max(0) - target.min(0))

        def run():
            return o3d.pipelines.registration.registration_icp(src, tgt, dist, start.matrix, est, crit)

        o3d_t, res = best_of(repeats, run)
        s = pf.Similarity.from_matrix(res.transformation)
        rows.append(("Open3D registration_icp (with_scaling, 50 it.)", o3d_t, *err(s.scale, s.rotation)))
    return rows


def bench_colorize(n_photos, w, h, grid, repeats, d):
    s = make_plane_scene(d / "scene", n_cams=min(n_photos, 4), w=w, h=h, f=0.95 * w)
    v, f = plane_mesh(grid)
    v = v.astype(np.float32)
    write_ply(d / "mesh.ply", v, f)
    cli_times = []
    for _ in range(repeats):
        out = cli("colorize", "--scan", d / "mesh.ply", "--cameras", s["model"], "--images", s["photos"],
                  "--out", d / "out.ply", "--quiet")
        cli_times.append(float(re.search(r"\(([0-9.]+) s\)", out).group(1)))
    py_t, _ = best_of(repeats, lambda: pf.colorize(v, f, cameras=s["model"], photos=s["photos"]))
    return [("photofuse CLI colorize (total, prints)", min(cli_times)), ("photofuse.colorize from Python", py_t)], len(v)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--target", type=int, default=200_000)
    ap.add_argument("--source", type=int, default=20_000)
    ap.add_argument("--size", default="800x600")
    ap.add_argument("--grid", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    w, h = map(int, args.size.split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        print(f"registration: target {args.target} points, source {args.source} (best of {args.repeats})")
        for name, t, ds, dr in bench_registration(args.target, args.source, args.repeats, d):
            print(f"  {name:50s} {t:8.3f} s   scale error {ds:.3f} %, rotation error {dr:.3f} deg")
        rows, n = bench_colorize(4, w, h, args.grid, args.repeats, d)
        print(f"colour projection: 4 photos of {w}x{h}, {n} vertices, consensus correction (best of {args.repeats})")
        for name, t in rows:
            print(f"  {name:50s} {t:8.3f} s")


if __name__ == "__main__":
    main()
