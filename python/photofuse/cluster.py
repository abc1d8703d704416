"""Tiled colouring on a Dask cluster: every tile of a `photofuse tiles plan` folder is one task.

The tasks run the `photofuse` command-line tool (``photofuse tiles colour --dir D --tile K``) on
whichever worker Dask picks, so every worker needs the tool and the same paths: the tile folder,
the scan, the cameras and the photos on a shared filesystem (NFS, Lustre, GPFS, CephFS). A local
test uses ``distributed.LocalCluster``; a Slurm, PBS or SGE cluster uses ``dask_jobqueue``
(``SLURMCluster(...)``, then ``cluster.scale(jobs=...)``) with the same code.

The tile jobs are independent and idempotent: a tile already done (its output checked against the
plan's digest and its checksum) is not submitted again, a failed tile leaves no output, and the
merge refuses to run until every tile is done, so a run that was killed or that lost workers is
finished by calling :func:`colour_tiled` again.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence

__all__ = ["TiledResult", "TileFailure", "cli", "tile_status", "plan_tiles", "colour_tiles", "merge_tiles", "colour_tiled"]


class TileFailure(RuntimeError):
    """Some tiles failed: ``failures`` maps each tile to the tool's message (which names the tile,
    its input file and the cause)."""

    def __init__(self, failures: Dict[int, str]):
        self.failures = failures
        lines = "\n".join(f"  tile {t}: {m}" for t, m in sorted(failures.items()))
        super().__init__(f"{len(failures)} tile(s) failed:\n{lines}")


@dataclass
class TiledResult:
    tiles: int
    #: Tiles coloured by this call.
    coloured: List[int] = field(default_factory=list)
    #: Tiles found done (an earlier run's).
    kept: List[int] = field(default_factory=list)
    #: The merge's report line.
    merge: str = ""


def cli(exe: Optional[str] = None) -> str:
    """The photofuse tool: ``exe``, else ``$PHOTOFUSE_CLI``, else ``photofuse`` on the PATH."""
    found = exe or os.environ.get("PHOTOFUSE_CLI") or shutil.which("photofuse")
    if not found:
        raise FileNotFoundError("the photofuse tool was not found: pass exe=, set PHOTOFUSE_CLI or put it on the PATH")
    return str(found)


def _run(args: Sequence[str], env: Optional[dict] = None) -> str:
    r = subprocess.run([str(a) for a in args], capture_output=True, text=True, env=env)
    if r.returncode != 0:
        message = r.stderr.strip().replace("photofuse: error: ", "")
        raise RuntimeError(message or f"{' '.join(map(str, args))} exited with {r.returncode}")
    return r.stdout


def tile_status(work_dir, exe: Optional[str] = None) -> dict:
    """``{"tiles": N, "done": [...], "missing": [...], "invalid": {"k": why}}``."""
    return json.loads(_run([cli(exe), "tiles", "status", "--json", "--dir", work_dir]))


def plan_tiles(scan, cameras, work_dir, images=None, image_list=None, masks=None, transform=None,
               tile_points: Optional[int] = None, max_memory: Optional[str] = None, best: int = 0,
               depth16: bool = False, correction: str = "consensus", exe: Optional[str] = None) -> str:
    """``photofuse tiles plan``: tiles and depth buffers in ``work_dir``, and with
    ``correction="consensus"`` the correction's fields fitted once for every tile (its summary
    line). ``correction`` is ``"consensus"``, ``"paper"`` or ``"off"``, as for ``colorize``."""
    args = [cli(exe), "tiles", "plan", "--quiet", "--scan", scan, "--cameras", cameras, "--dir", work_dir,
            "--best", str(best), "--correction", correction]
    for flag, value in (("--images", images), ("--image-list", image_list), ("--masks", masks),
                        ("--transform", transform), ("--tile-points", tile_points), ("--max-memory", max_memory)):
        if value is not None:
            args += [flag, str(value)]
    if depth16:
        args.append("--depth16")
    return _run(args).strip()


def _colour_one(exe: str, work_dir: str, tile: int, threads: Optional[int]) -> int:
    """One tile job (runs on a Dask worker)."""
    env = dict(os.environ)
    if threads:
        env["RAYON_NUM_THREADS"] = str(threads)
    _run([exe, "tiles", "colour", "--quiet", "--dir", work_dir, "--tile", str(tile)], env=env)
    return tile


def colour_tiles(work_dir, client, exe: Optional[str] = None, threads_per_job: Optional[int] = None,
                 retries: int = 1) -> TiledResult:
    """Submits every tile that is not done to ``client`` (a ``distributed.Client``), one task a
    tile, and waits. Raises :class:`TileFailure` naming the tiles that still failed after
    ``retries`` retries; the tiles that succeeded stay done for the next call."""
    from distributed import wait

    exe = cli(exe)
    work_dir = str(Path(work_dir).resolve())
    status = tile_status(work_dir, exe)
    todo = sorted(status["missing"] + [int(k) for k in status["invalid"]])
    futures = [
        client.submit(_colour_one, exe, work_dir, t, threads_per_job, key=f"photofuse-tile-{t}-{Path(work_dir).name}",
                      pure=False, retries=retries)
        for t in todo
    ]
    wait(futures)
    failures = {}
    coloured = []
    for t, f in zip(todo, futures):
        if f.status == "finished":
            coloured.append(t)
        else:
            failures[t] = str(f.exception())
    if failures:
        raise TileFailure(failures)
    return TiledResult(tiles=status["tiles"], coloured=coloured, kept=sorted(status["done"]))


def merge_tiles(work_dir, out, max_memory: Optional[str] = None, exe: Optional[str] = None) -> str:
    """``photofuse tiles merge``: checks every tile and writes the coloured PLY (its summary line)."""
    args = [cli(exe), "tiles", "merge", "--quiet", "--dir", work_dir, "--out", out]
    if max_memory is not None:
        args += ["--max-memory", max_memory]
    return _run(args).strip()


def colour_tiled(scan, cameras, out, work_dir, client, images=None, image_list=None, masks=None, transform=None,
                 tile_points: Optional[int] = None, max_memory: Optional[str] = None, best: int = 0,
                 depth16: bool = False, correction: str = "consensus", exe: Optional[str] = None,
                 threads_per_job: Optional[int] = None, retries: int = 1) -> TiledResult:
    """Plan (or reuse ``work_dir``'s plan when it was made for the same inputs; one made for other
    inputs is refused), colour every tile not done on the cluster, merge into ``out``."""
    plan_tiles(scan, cameras, work_dir, images=images, image_list=image_list, masks=masks, transform=transform,
               tile_points=tile_points, max_memory=max_memory, best=best, depth16=depth16, correction=correction,
               exe=exe)
    result = colour_tiles(work_dir, client, exe=exe, threads_per_job=threads_per_job, retries=retries)
    result.merge = merge_tiles(work_dir, out, max_memory=max_memory, exe=exe)
    return result
