#!/usr/bin/env bash
# The C boundary under a memory checker, on a subset of cpp_host's tests that stays short:
#  1. AddressSanitizer + UndefinedBehaviorSanitizer: cpp_host configured with
#     -DPHOTOFUSE_SANITIZE=ON (the host, its tests and the C consumer instrumented; the Rust
#     library linked as cargo built it, shared), the subset run by ctest;
#  2. valgrind memcheck (--error-exitcode=1, definite and indirect leaks are errors, no
#     suppressions) on the uninstrumented shared build's C/C++ test executables: it sees the
#     Rust library's own memory accesses, which ASan does not instrument.
# Run from the repository root after cpp_host/run_ctest.sh (it reuses the stage and the shared
# build; it makes them when missing):
#   bash cpp_host/run_sanitizers.sh
# Environment: JOBS (default 2), SKIP_ASAN=1 / SKIP_VALGRIND=1 to run one half.
set -euo pipefail

root=$(pwd)
if [[ ! -f "$root/Cargo.toml" || ! -f "$root/cpp_host/CMakeLists.txt" ]]; then
  echo "run_sanitizers.sh: run me from the repository root (where Cargo.toml is)" >&2
  exit 2
fi
jobs=${JOBS:-2}
target_dir=${CARGO_TARGET_DIR:-$root/target}
stage="$target_dir/stage"

if [[ ! -f "$stage/lib/cmake/photofuse/photofuseConfig.cmake" ]]; then
  echo "==> cargo build --release, staging into $stage"
  cargo build --release
  cmake -DPREFIX="$stage" -DCARGO_TARGET_DIR="$target_dir" -DPROFILE=release -DSOURCE_DIR="$root" \
    -P "$root/cmake/install.cmake"
fi

# The C consumer, the C ABI's error paths from C++ (several threads), the ABI check, the
# camera reader and colour projection end to end (PCL, OpenCV), and the CLI reading cameras
# and colouring a mesh.
subset_targets=(header_c11 abi_check error_paths consumer_c cameras_colmap colorize_synthetic photofuse_host)
subset_tests='^(header_c11|abi_check|error_paths|consumer_c|cameras_colmap|colorize_synthetic|cli_cameras|cli_cameras_no_points|cli_cameras_missing|cli_colorize)$'

if [[ -z ${SKIP_ASAN:-} ]]; then
  build="$target_dir/cpp_host_asan"
  echo "==> ASan+UBSan: configure and build in $build"
  start=$SECONDS
  cmake -S "$root/cpp_host" -B "$build" -DCMAKE_PREFIX_PATH="$stage" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DPHOTOFUSE_SANITIZE=ON >/dev/null
  cmake --build "$build" -j"$jobs" --target "${subset_targets[@]}"
  echo "==> ASan+UBSan: build took $((SECONDS - start)) s; ctest"
  start=$SECONDS
  # Leak detection on, with no suppressions: none of these tests leaks, Rust std, rayon, PCL
  # and OpenCV included (what stays allocated at exit is reachable). UBSan stops at the first
  # report. The Rust library itself is not instrumented: ASan sees its calls into the C
  # allocator and libc, not its own loads and stores; valgrind, below, sees those.
  ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1" \
  UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1" \
    ctest --test-dir "$build" --output-on-failure -R "$subset_tests"
  echo "==> ASan+UBSan: ctest took $((SECONDS - start)) s"
fi

if [[ -z ${SKIP_VALGRIND:-} ]]; then
  build="$target_dir/cpp_host_shared"
  if [[ ! -x "$build/consumer_c" ]]; then
    cmake -S "$root/cpp_host" -B "$build" -DCMAKE_PREFIX_PATH="$stage" -DCMAKE_BUILD_TYPE=Release >/dev/null
  fi
  cmake --build "$build" -j"$jobs" --target header_c11 abi_check error_paths consumer_c cameras_colmap
  echo "==> valgrind memcheck"
  start=$SECONDS
  work="$build/valgrind_data"
  rm -rf "$work" && mkdir -p "$work"
  status=0
  for t in header_c11 abi_check consumer_c error_paths cameras_colmap; do
    echo "--- valgrind $t"
    if ! (cd "$work" && valgrind --quiet --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=definite,indirect \
          --show-leak-kinds=definite,indirect "$build/$t" >"$t.log" 2>&1); then
      cat "$work/$t.log"
      echo "run_sanitizers.sh: valgrind reports errors in $t" >&2
      status=1
    fi
  done
  echo "==> valgrind: took $((SECONDS - start)) s"
  exit $status
fi
