#!/usr/bin/env bash
# Builds photofuse, stages it, and builds + tests cpp_host twice: against the shared
# library and against the static one. Run from the repository root:
#   bash cpp_host/run_ctest.sh
# Environment: CARGO (default cargo), JOBS (default 2), CTEST_ARGS (extra ctest arguments).
set -euo pipefail

root=$(pwd)
if [[ ! -f "$root/Cargo.toml" || ! -f "$root/cpp_host/CMakeLists.txt" ]]; then
  echo "run_ctest.sh: run me from the repository root (where Cargo.toml is)" >&2
  exit 2
fi
jobs=${JOBS:-2}
target_dir=${CARGO_TARGET_DIR:-$root/target}
stage="$target_dir/stage"

echo "==> cargo build --release"
"${CARGO:-cargo}" build --release

echo "==> staging into $stage"
cmake -DPREFIX="$stage" -DCARGO_TARGET_DIR="$target_dir" -DPROFILE=release -DSOURCE_DIR="$root" \
  -P "$root/cmake/install.cmake"

status=0
for variant in shared static; do
  build="$target_dir/cpp_host_$variant"
  static=OFF
  [[ $variant == static ]] && static=ON
  echo "==> cpp_host ($variant): configure in $build"
  cmake -S "$root/cpp_host" -B "$build" -DCMAKE_PREFIX_PATH="$stage" -DCMAKE_BUILD_TYPE=Release \
    -DPF_LINK_STATIC=$static
  echo "==> cpp_host ($variant): build"
  cmake --build "$build" -j"$jobs"
  echo "==> cpp_host ($variant): ctest"
  # shellcheck disable=SC2086
  if ! (cd "$build" && ctest --output-on-failure ${CTEST_ARGS:-}); then
    echo "run_ctest.sh: ctest failed for the $variant build" >&2
    status=1
  fi
done
exit $status
