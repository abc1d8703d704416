#!/usr/bin/env python3
"""Registration benchmark against Open3D, on the scene `photofuse demo --out DIR` writes.

    python3 benches/compare_registration.py DIR [--rotation-deg 10] [--scale-off 0.05]

Writes DIR/start.json (the truth disturbed by a rotation about a seeded random axis and a
scale factor, about the source centroid: the same start for every tool), runs Open3D's
registration_icp with TransformationEstimationPointToPoint(with_scaling=True) from it, and
prints wall time and errors. `--evaluate NAME=FILE.json ...` also scores transform JSON files
(photofuse's, PCL's) with the same metric: rotation error (deg), scale error (%), and the
distance between where the estimate and the truth put the source centroid, as % of the
target's bounding-box diagonal.
"""
import argparse
import json
import time

import numpy as np
import open3d as o3d


def load_json(path):
    with open(path) as f:
        d = json.load(f)
    return float(d["scale"]), np.array(d["rotation"], float), np.array(d["translation"], float)


def to_matrix(s, r, t):
    m = np.eye(4)
    m[:3, :3] = s * r
    m[:3, 3] = t
    return m


def from_matrix(m):
    sr = m[:3, :3]
    s = np.cbrt(np.linalg.det(sr))
    return s, sr / s, m[:3, 3].copy()


def errors(est, truth, centroid, diag):
    (s1, r1, t1), (s0, r0, t0) = est, truth
    d = r1 @ r0.T
    angle = np.degrees(np.arccos(np.clip((np.trace(d) - 1) / 2, -1, 1)))
    p1 = s1 * r1 @ centroid + t1
    p0 = s0 * r0 @ centroid + t0
    return angle, 100 * abs(s1 / s0 - 1), 100 * np.linalg.norm(p1 - p0) / diag


def write_json(path, s, r, t):
    with open(path, "w") as f:
        json.dump({"maps": "target_from_source", "scale": s, "rotation": r.tolist(), "translation": t.tolist()}, f, indent=2)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--rotation-deg", type=float, default=10.0)
    ap.add_argument("--scale-off", type=float, default=0.05)
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument("--max-distance", type=float, default=0.05, help="fraction of the target diagonal")
    ap.add_argument("--evaluate", nargs="*", default=[])
    a = ap.parse_args()

    src = o3d.io.read_point_cloud(f"{a.dir}/sfm.ply")
    tgt = o3d.io.read_point_cloud(f"{a.dir}/scan.ply")
    ps, pt = np.asarray(src.points), np.asarray(tgt.points)
    centroid = ps.mean(axis=0)
    diag = np.linalg.norm(pt.max(axis=0) - pt.min(axis=0))
    truth = load_json(f"{a.dir}/truth.json")

    # The start: truth, then a disturbance about where the source centroid lands.
    rng = np.random.default_rng(12345)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    dist_r = o3d.geometry.get_rotation_matrix_from_axis_angle(axis * np.radians(a.rotation_deg))
    s0, r0, t0 = truth
    c_t = s0 * r0 @ centroid + t0
    f = 1 + a.scale_off
    start_s, start_r = s0 * f, dist_r @ r0
    start = (start_s, start_r, c_t - start_s * start_r @ centroid)
    write_json(f"{a.dir}/start.json", *start)
    print(f"start: rotation {errors(start, truth, centroid, diag)[0]:.2f} deg, scale {errors(start, truth, centroid, diag)[1]:.2f} % off")

    crit = o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=a.iterations)
    est = o3d.pipelines.registration.TransformationEstimationPointToPoint(with_scaling=True)
    t = time.perf_counter()
    res = o3d.pipelines.registration.registration_icp(src, tgt, a.max_distance * diag, to_matrix(*start), est, crit)
    secs = time.perf_counter() - t
    o3 = from_matrix(np.asarray(res.transformation))
    write_json(f"{a.dir}/open3d.json", *o3)
    e = errors(o3, truth, centroid, diag)
    print(f"open3d registration_icp with_scaling: {secs:.2f} s, rotation {e[0]:.4f} deg, scale {e[1]:.4f} %, translation {e[2]:.4f} %, fitness {res.fitness:.3f}")
    for item in a.evaluate:
        name, path = item.split("=", 1)
        e = errors(load_json(path), truth, centroid, diag)
        print(f"{name}: rotation {e[0]:.4f} deg, scale {e[1]:.4f} %, translation {e[2]:.4f} %")


if __name__ == "__main__":
    main()
