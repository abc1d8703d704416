#!/usr/bin/env bash
# Byte-identical before/after: builds the CLI and the C library at two revisions, runs every
# output path on the same generated scene with each, and `cmp`s what they wrote.
#
#   bash scripts/same_outputs.sh REV_A REV_B [WORK_DIR]     (REUSE_A=1: keep REV_A's outputs)
#
# Each revision is checked out in a temporary git worktree under /tmp (removed afterwards; this
# checkout itself when it is at that revision, clean) and built with CARGO_TARGET_DIR pointing at
# this checkout's target/ (dependencies are shared; only photofuse itself is rebuilt). Builds are
# kept in WORK_DIR by commit, so a second call rebuilds nothing. The scene is rendered once, by this checkout's
# `tests/projection_scale.rs` `generate_textured` at a small size (a vase, 14 photos of 800x1066
# with masks, cameras disturbed as in the FZ36147-scale benchmark, so the correction moves colours;
# `sparse_true/` holds the exact cameras). The runs, per revision:
#   colorize      consensus, paper and off with the disturbed cameras; consensus with the exact ones
#   colorize      tiled (--tile-points), consensus and off
#   tiles         plan, colour every tile, merge (consensus)
#   run           --cameras-in-scan-frame (no SfM): coloured.ply, project.mlp, transform.json,
#                 cameras/ and the report's PNGs (report.html and run.json hold timings)
#   C ABI         python/photofuse `colorize` (pf_project_colors) through each revision's
#                 libphotofuse.so: colours (float and 8-bit), weights, photo counts, displacements
# Timings and paths differ by nature in logs and reports; those files are listed, not compared.
# Exit status 0 when every compared output is identical, 1 otherwise.
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: $0 REV_A REV_B [WORK_DIR]" >&2; exit 2; }
REPO="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${3:-/tmp/pf_same_outputs}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$REPO/target}"
export CARGO_BUILD_JOBS="${CARGO_BUILD_JOBS:-2}"
export RAYON_NUM_THREADS="${RAYON_NUM_THREADS:-2}"
mkdir -p "$WORK"
SCENE="$WORK/scene"

# 1. The scene (once; kept between calls).
if [ ! -f "$SCENE/scan.ply" ]; then
  echo "== scene: $SCENE"
  (cd "$REPO" && PF_SCALE_DIR="$SCENE" PF_SCALE_GRID=260 PF_SCALE_PHOTOS=14 PF_SCALE_WIDTH=800 \
    PF_SCALE_HEIGHT=1066 nice -n 10 cargo test -q --release --all-features --test projection_scale -- \
    --ignored --exact generate_textured >"$WORK/scene.log" 2>&1) || { cat "$WORK/scene.log"; exit 1; }
fi

# 2. Per revision: build in a temporary worktree, keep the binary, the library and the Python
#    package, remove the worktree.
build() {
  local rev="$1" sha dest tree
  sha="$(git -C "$REPO" rev-parse --short=9 "$rev^{commit}")"
  dest="$WORK/$sha"
  if [ -x "$dest/bin/photofuse" ] && [ -f "$dest/bin/libphotofuse.so" ]; then
    echo "$sha"
    return
  fi
  # This checkout itself when it is at the revision with nothing changed (its own build is then
  # reused); otherwise a temporary worktree.
  local in_place=0
  if [ "$(git -C "$REPO" rev-parse HEAD)" = "$(git -C "$REPO" rev-parse "$sha^{commit}")" ] &&
    [ -z "$(git -C "$REPO" status --porcelain -- src build.rs Cargo.toml Cargo.lock python include)" ]; then
    tree="$REPO"
    in_place=1
  else
    tree="$(mktemp -d /tmp/pf_same_tree.XXXXXX)"
    rmdir "$tree"
    git -C "$REPO" worktree add -q --detach "$tree" "$sha" >&2
  fi
  remove_tree() { [ "$in_place" = 1 ] || git -C "$REPO" worktree remove --force "$tree" >&2; }
  echo "== build $rev ($sha) in $tree" >&2
  if ! (cd "$tree" && nice -n 10 cargo build -q --release --all-features --bin photofuse --lib >&2); then
    remove_tree
    echo "build of $rev failed" >&2
    exit 1
  fi
  mkdir -p "$dest/bin"
  cp "$CARGO_TARGET_DIR/release/photofuse" "$CARGO_TARGET_DIR/release/libphotofuse.so" "$dest/bin/"
  rm -rf "$dest/py"
  mkdir -p "$dest/py"
  cp -r "$tree/python/photofuse" "$dest/py/photofuse"
  remove_tree
  echo "$sha"
}

# 3. Per revision: every output path on the scene, into WORK/out_SIDE.
outputs() {
  # Written under one path for both revisions (paths end up in some files), then moved.
  local sha="$1" side="$2" o="$WORK/current" b="$WORK/$1/bin/photofuse"
  rm -rf "$o" "$WORK/out_$side"
  mkdir -p "$o"
  local common=(--quiet --scan "$SCENE/scan.ply" --images "$SCENE/photos" --masks "$SCENE/masks")
  echo "== outputs of $sha ($side)" >&2
  "$b" colorize "${common[@]}" --cameras "$SCENE/sparse" --out "$o/colorize_consensus.ply" >"$o/log_colorize_consensus.txt" 2>&1
  "$b" colorize "${common[@]}" --cameras "$SCENE/sparse" --correction paper --out "$o/colorize_paper.ply" >"$o/log_colorize_paper.txt" 2>&1
  "$b" colorize "${common[@]}" --cameras "$SCENE/sparse" --no-correction --out "$o/colorize_off.ply" >"$o/log_colorize_off.txt" 2>&1
  "$b" colorize "${common[@]}" --cameras "$SCENE/sparse_true" --out "$o/colorize_exact_consensus.ply" >"$o/log_colorize_exact.txt" 2>&1
  "$b" colorize "${common[@]}" --cameras "$SCENE/sparse" --tile-points 20000 --work-dir "$o/tiled_consensus.work" \
    --out "$o/colorize_tiled_consensus.ply" >"$o/log_colorize_tiled_consensus.txt" 2>&1
  "$b" colorize "${common[@]}" --cameras "$SCENE/sparse" --no-correction --tile-points 20000 \
    --work-dir "$o/tiled_off.work" --out "$o/colorize_tiled_off.ply" >"$o/log_colorize_tiled_off.txt" 2>&1
  "$b" tiles plan "${common[@]}" --cameras "$SCENE/sparse" --tile-points 20000 --dir "$o/tiles.work" >"$o/log_tiles.txt" 2>&1
  local n
  n="$(python3 -c "import json,sys; print(len(json.load(open(sys.argv[1]))['tiles']))" "$o/tiles.work/plan.json")"
  for ((t = 0; t < n; t++)); do
    "$b" tiles colour --quiet --dir "$o/tiles.work" --tile "$t" >>"$o/log_tiles.txt" 2>&1
  done
  "$b" tiles merge --quiet --dir "$o/tiles.work" --out "$o/tiles_merged.ply" >>"$o/log_tiles.txt" 2>&1
  echo "$n" >"$o/tiles_count.txt"
  "$b" run "${common[@]}" --cameras "$SCENE/sparse" --cameras-in-scan-frame --out "$o/run" >"$o/log_run.txt" 2>&1
  PYTHONPATH="$WORK/$sha/py" PHOTOFUSE_LIBRARY="$WORK/$sha/bin/libphotofuse.so" python3 - "$SCENE" "$o" <<'EOF' >"$o/log_python.txt" 2>&1
import sys, numpy as np
import photofuse  # the revision's python/photofuse, copied to $WORK/<sha>/py
scene, out = sys.argv[1], sys.argv[2]
for name, cams in (("consensus", "sparse"), ("exact", "sparse_true")):
    r = photofuse.colorize(f"{scene}/scan.ply", cameras=f"{scene}/{cams}", photos=f"{scene}/photos",
                           masks=f"{scene}/masks")
    for field in ("colors", "colors_float", "weight_sum", "n_photos", "displacement_px"):
        np.save(f"{out}/abi_{name}_{field}.npy", np.ascontiguousarray(getattr(r, field)))
EOF
  echo "$sha" >"$o/.revision"
  mv "$o" "$WORK/out_$side"
}

A="$(build "$1")"
B="$(build "$2")"
# REUSE_A=1: keep WORK/out_A when it was made from the same commit (a second call against a
# new REV_B).
if [ "${REUSE_A:-0}" = 1 ] && [ "$(cat "$WORK/out_A/.revision" 2>/dev/null)" = "$A" ]; then
  echo "== outputs of $A (A): kept from an earlier call" >&2
else
  outputs "$A" A
fi
outputs "$B" B

# 4. Compare.
status=0
echo "== $1 ($A) against $2 ($B)"
cd "$WORK/out_A"
compared=0
while IFS= read -r f; do
  case "$f" in
    run/coloured.ply|run/project.mlp|run/transform.json|run/cameras/*|run/report/*.png) ;;
    log_*|.revision|*.work/*|run/*) continue ;;
  esac
  compared=$((compared + 1))
  if [ ! -f "$WORK/out_B/$f" ]; then
    echo "MISSING in $B: $f"; status=1
  elif cmp -s "$f" "$WORK/out_B/$f"; then
    echo "identical  $f ($(stat -c %s "$f") bytes)"
  else
    echo "DIFFERENT  $f"; status=1
  fi
done < <(find . -type f | sed 's|^\./||' | sort)
echo "not compared (timings, paths): $(cd "$WORK/out_A" && find run -type f | sed 's|^run/||' | grep -Ev '^(coloured.ply|project.mlp|transform.json|cameras/.*|report/.*[.]png)$' | grep -v '^work/' | sort | tr '\n' ' ')"
echo "$compared outputs compared: $([ $status -eq 0 ] && echo all identical || echo SOME DIFFER)"
exit $status
