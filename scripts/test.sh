#!/usr/bin/env bash
# The test command of the README and of CI: installs packages, then configures, builds and runs
# every test suite in each configuration the product ships in:
#   release  g++ Release build, all tests, then the frame benchmark on a small database and a
#            2-minute soak of the live chain
#   asan     g++ with -fsanitize=address,undefined, all tests
#   aarch64  cross build for 64-bit ARM boards, all tests under qemu-aarch64
#   armhf    cross build for 32-bit ARM boards, board-only (no tools, no tests): core, hal,
#            platform and the `sparsecap` program
#   fuzz     clang libFuzzer targets, each run for a bounded time from the committed corpus
#   format   every tracked C++ file as .clang-format says (clang-format-14; seconds, run first)
# Usage: scripts/test.sh [CONFIG...]   (default: all of them, in that order)
# Environment: SPARSECAP_SKIP_INSTALL=1 skips the package step; FUZZ_SECONDS (default 24: eight
# targets in about the 3 minutes five had at 36 s) is the time each fuzz target runs; BUILD_ROOT (default build/) holds the build trees.
set -euo pipefail
cd "$(dirname "$0")/.."

configs=("$@")
[ ${#configs[@]} -gt 0 ] || configs=(format release asan aarch64 armhf fuzz)
build_root=${BUILD_ROOT:-build}
fuzz_seconds=${FUZZ_SECONDS:-24}
# One more job than cores: the compiles are memory-light and some time goes to I/O.
jobs=$(( $(nproc) + 1 ))

if [ "${SPARSECAP_SKIP_INSTALL:-0}" != 1 ]; then
  bash scripts/install-deps.sh
fi
if [ ! -d ../shared/mocap ]; then
  echo "test.sh: ../shared/mocap not found: suites that need the shared motion capture will be skipped"
fi

step() { echo; echo "==== $* ($(date +%H:%M:%S))"; }

configure_build() {  # name, [--target T...], cmake args...
  local name=$1; shift
  local targets=()
  while [ "${1:-}" = --target ]; do targets+=(--target "$2"); shift 2; done
  step "configure and build: $name"
  cmake -S . -B "$build_root/$name" -G Ninja "$@" >"$build_root/$name.configure.log" 2>&1 ||
    { cat "$build_root/$name.configure.log"; return 1; }
  cmake --build "$build_root/$name" -j "$jobs" "${targets[@]}"
}

run_ctest() {  # name
  step "ctest: $1"
  ctest --test-dir "$build_root/$1" --output-on-failure -j "$jobs"
}

mkdir -p "$build_root"
for config in "${configs[@]}"; do
  case $config in
    format)
      step "format: clang-format-14 --dry-run over the tracked C++ files"
      git ls-files -z '*.cpp' '*.h' | xargs -0 -P "$jobs" -n 16 clang-format-14 --style=file --dry-run --Werror ||
        { echo "test.sh: files differ from .clang-format: run clang-format-14 -i on them"; exit 1; } ;;
    release)
      configure_build release -DCMAKE_BUILD_TYPE=Release
      run_ctest release
      if [ -d ../shared/mocap ]; then
        # The frame benchmark on a small database, so it cannot rot (seconds; figures, not a test).
        # The full 1M-pose run is in docs/results.md, "Frame time".
        step "frame benchmark: 10k poses"
        bench_args=(--sizes 10000 --train 'cmu-daz/088/*' --db-dir "$build_root/bench-db")
        "$build_root/release/tools/sparsecap-tool" bench "${bench_args[@]}" --frames 300 | grep -v '^eval: '
        scripts/frame-instructions.sh --tool "$build_root/release/tools/sparsecap-tool" "${bench_args[@]}" --frames 50
        scripts/frame-instructions.sh --tool "$build_root/release/tools/sparsecap-tool" "${bench_args[@]}" --frames 50 --methods krr
      fi
      step "soak: 2 minutes of the live chain (scripts/soak.sh)"
      BUILD_DIR="$build_root/release" LIVE_JOBS="$jobs" bash scripts/soak.sh 2 ;;
    asan)
      # Release flags keep the sanitized build and its run short; -g only costs time here.
      configure_build asan -DCMAKE_BUILD_TYPE=Release -DSPARSECAP_SANITIZE=address,undefined
      ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 run_ctest asan ;;
    aarch64)
      configure_build aarch64 -DCMAKE_BUILD_TYPE=Release \
        -DCMAKE_TOOLCHAIN_FILE="$PWD/toolchains/aarch64-linux-gnu.cmake"
      run_ctest aarch64 ;;
    armhf)
      configure_build armhf -DCMAKE_BUILD_TYPE=Release -DSPARSECAP_BUILD_TOOLS=OFF -DSPARSECAP_BUILD_TESTS=OFF \
        -DCMAKE_TOOLCHAIN_FILE="$PWD/toolchains/arm-linux-gnueabihf.cmake" ;;
    fuzz)
      CXX=clang++ configure_build fuzz --target sparsecap_fuzz_targets -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        -DSPARSECAP_FUZZ=ON -DSPARSECAP_BUILD_TESTS=ON
      step "fuzz: ${fuzz_seconds}s per target"
      shopt -s nullglob
      for target in "$build_root"/fuzz/tests/fuzz_*; do
        [ -x "$target" ] || continue
        corpus_name=${target##*/fuzz_}; corpus_name=${corpus_name%%_*}
        corpus=tests/fuzz/corpus/$corpus_name
        work=$(mktemp -d)
        echo "-- $(basename "$target") from $corpus"
        "$target" -max_total_time="$fuzz_seconds" -print_final_stats=1 "$work" "$corpus" 2>"$work.log" ||
          { tail -60 "$work.log"; echo "fuzz target $(basename "$target") failed"; exit 1; }
        grep -E "stat::number_of_executed_units|Done" "$work.log" | tail -2
        rm -rf "$work" "$work.log"
      done ;;
    *) echo "test.sh: unknown configuration '$config' (format release asan aarch64 armhf fuzz)" >&2; exit 2 ;;
  esac
done
step "all configurations passed: ${configs[*]}"
