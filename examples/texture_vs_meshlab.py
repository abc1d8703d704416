#!/usr/bin/env python3
"""MeshLab's "Parameterization + texturing from registered rasters" on a project photofuse wrote.

Driven by ``examples/texture_vs_meshlab.rs`` (which writes the project, runs photofuse on the
same inputs and scores both)::

    QT_PLUGIN_PATH=/usr/lib/x86_64-linux-gnu/qt5/plugins QT_QPA_PLATFORM=xcb \
        xvfb-run -a -s "-screen 0 1280x1024x24" \
        python3 examples/texture_vs_meshlab.py project.mlp OUT_DIR TEXTURE_SIZE

Loads the project (its one mesh and its rasters), runs
``compute_texcoord_parametrization_and_texture_from_registered_rasters`` with a square texture of
``TEXTURE_SIZE`` pixels a side and the photos' alpha as a mask weight (the photos carry their
masks as alpha, as photofuse reads them), and saves ``OUT_DIR/meshlab.obj`` with its wedge
texture coordinates and ``meshlab.png``. Prints one JSON line: the filter's wall seconds, the
project's load seconds and the files.
"""

from __future__ import annotations

import json
import os
import sys
import time

import pymeshlab


def main(argv: list[str]) -> int:
    if len(argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    project, out, size = argv[0], argv[1], int(argv[2])
    os.makedirs(out, exist_ok=True)
    start = time.perf_counter()
    ms = pymeshlab.MeshSet()
    ms.load_project(project)
    load_seconds = time.perf_counter() - start
    if ms.mesh_number() != 1 or ms.raster_number() == 0:
        print(f"{project}: {ms.mesh_number()} meshes, {ms.raster_number()} rasters (want 1 and some)", file=sys.stderr)
        return 1
    # The filter writes its texture into the folder of the current mesh's file: work in OUT.
    os.chdir(out)
    start = time.perf_counter()
    ms.apply_filter(
        "compute_texcoord_parametrization_and_texture_from_registered_rasters",
        texturesize=size,
        texturename="meshlab.png",
        usealphaweight=True,
    )
    seconds = time.perf_counter() - start
    obj = os.path.join(out, "meshlab.obj")
    ms.save_current_mesh(obj, save_wedge_texcoord=True, save_textures=True)
    m = ms.current_mesh()
    print(
        json.dumps(
            {
                "seconds": seconds,
                "load_seconds": load_seconds,
                "obj": obj,
                "textures": [m.texture_name(k) for k in range(m.texture_number())] if hasattr(m, "texture_name") else [],
                "faces": m.face_number(),
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
