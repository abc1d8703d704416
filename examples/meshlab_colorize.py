#!/usr/bin/env python3
"""The MeshLab user's chain with photofuse inside PyMeshLab.

Load the project MeshLab saved (a mesh and its aligned rasters), colour the mesh from the
rasters' photos with photofuse's local error correction, save the coloured PLY and a project
MeshLab opens (the coloured mesh with the same rasters)::

    QT_QPA_PLATFORM=offscreen python3 examples/meshlab_colorize.py project.mlp out/ \
        [--correction consensus|paper|off] [--masks masks/]

Needs ``pip install ./python pymeshlab``.
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pymeshlab  # noqa: E402

import photofuse  # noqa: E402
import photofuse.meshlab  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("project", help="the MeshLab project (.mlp) with the mesh and aligned rasters")
    ap.add_argument("out", help="output folder: coloured.ply and project.mlp")
    ap.add_argument("--correction", default="consensus", choices=["consensus", "paper", "off"])
    ap.add_argument("--masks", help="a folder of masks named by the photos' file stems")
    args = ap.parse_args(argv)

    os.makedirs(args.out, exist_ok=True)
    ms = pymeshlab.MeshSet()
    ms.load_project(args.project)
    print(f"loaded {args.project}: {ms.mesh_number()} mesh(es), {ms.raster_number()} raster(s)")
    try:
        new_id, result = photofuse.meshlab.colorize(
            ms, cameras=args.project, correction=args.correction, masks=args.masks,
            progress=lambda stage, done, total: print(f"  {stage} {done}/{total}", file=sys.stderr),
        )
    except photofuse.Error as e:
        print(f"photofuse: {e}", file=sys.stderr)
        return 1
    seen = int(result.seen.sum())
    print(f"coloured {seen} of {len(result.colors)} vertices (correction {result.correction.mode}, "
          f"mean displacement {result.correction.mean_displacement_px:.2f} px)")
    ply = os.path.join(args.out, "coloured.ply")
    ms.save_current_mesh(ply, save_vertex_color=True, save_vertex_quality=True)
    # Keep only the coloured mesh in the saved project, with the project's rasters.
    for mid in [m for m in range(new_id) if ms.mesh_id_exists(m)]:
        ms.set_current_mesh(mid)
        ms.delete_current_mesh()
    ms.set_current_mesh(new_id)
    project = os.path.join(os.path.abspath(args.out), "project.mlp")
    ms.save_project(project)
    print(f"wrote {ply} and {project}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
