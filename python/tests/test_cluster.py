"""Tiled colouring on a real Dask cluster (``distributed.LocalCluster``, two worker processes):
the merged PLY equals the in-memory colouring, a lost tile is redone alone, a failing tile is
named with its cause and never merged."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from conftest import cli_path, make_plane_scene, plane_mesh, read_ply_vertices, write_ply

distributed = (
    pytest.importorskip(
        "distributed", reason="needs dask's distributed: pip install './python[test]' (or pip install 'dask[distributed]')"
    )
    if not os.environ.get("CI")
    else __import__("distributed")
)

from photofuse.cluster import TileFailure, colour_tiled, colour_tiles  # noqa: E402


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_tiles_on_dask_equal_the_in_memory_colouring(tmp_path, cli, client):
    # With the default consensus correction: its fields fitted once by the plan, applied by
    # every tile job.
    s = make_plane_scene(tmp_path, n_cams=3, masks=True)
    v, f = plane_mesh(61)
    scan = tmp_path / "mesh.ply"
    write_ply(scan, v, f)
    memory = tmp_path / "memory.ply"
    cli("colorize", "--quiet", "--scan", scan, "--cameras", s["model"], "--images", s["photos"], "--masks",
        s["mask_dir"], "--out", memory)
    out = tmp_path / "tiled.ply"
    work = tmp_path / "work"
    exe = str(cli_path())
    kw = dict(images=s["photos"], masks=s["mask_dir"], tile_points=500, exe=exe, threads_per_job=1)
    result = colour_tiled(scan, s["model"], out, work, client, **kw)
    assert result.tiles >= 7 and sorted(result.coloured) == list(range(result.tiles)) and result.kept == []
    a, b = read_ply_vertices(out), read_ply_vertices(memory)
    assert a.dtype == b.dtype
    for name in b.dtype.names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert (b["scalar_n_photos"] > 0).sum() > len(b) // 2

    # A tile lost (a worker's disk, a cleanup): only that tile is coloured again.
    for ext in ("ply", "json"):
        (work / "out" / f"tile_000003.{ext}").unlink()
    result = colour_tiled(scan, s["model"], out, work, client, **kw)
    assert result.coloured == [3] and len(result.kept) == result.tiles - 1
    np.testing.assert_array_equal(read_ply_vertices(out), b)

    # A photo gone: planning again names it; a tile job on the cluster fails naming the tile
    # and the photo, and the merge does not run.
    stamp = out.stat().st_mtime_ns
    photo = Path(s["paths"][0])
    shutil.move(photo, tmp_path / "moved.png")
    (work / "out" / "tile_000002.json").unlink()
    with pytest.raises(RuntimeError, match=photo.name):
        colour_tiled(scan, s["model"], out, work, client, **kw)
    with pytest.raises(TileFailure) as e:
        colour_tiles(work, client, exe=exe, retries=0)
    assert list(e.value.failures) == [2]
    assert "tile 2" in e.value.failures[2] and photo.name in e.value.failures[2]
    assert out.stat().st_mtime_ns == stamp
    shutil.move(tmp_path / "moved.png", photo)
