#!/usr/bin/env bash
# Footprint of a build of the board program: the size of the `sparsecap` binary (file, stripped,
# and its text/data/bss), then sparsecap-footprint on a blob: heap bytes at start-up and in the
# frame loop, the loop's stack high-water mark, resident memory with the blob mapped. An aarch64
# build runs under qemu-aarch64 (single-threaded; qemu-user here cannot start threads).
# Usage: scripts/footprint.sh BUILD_DIR BLOB [sparsecap-footprint options, e.g. --frames 500]
#   e.g. scripts/footprint.sh build-a64 /tmp/sparsecap-bench-db/bench-1000000-*.blob
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: scripts/footprint.sh BUILD_DIR BLOB [OPTIONS...]" >&2; exit 2; }
build=$1 blob=$2
shift 2
program=$build/sparsecap
footprint=$build/tools/bench/sparsecap-footprint
[ -x "$program" ] && [ -x "$footprint" ] ||
  { echo "footprint.sh: build the targets first: cmake --build $build --target sparsecap sparsecap-footprint" >&2; exit 1; }

run=()
prefix=""
if readelf -h "$program" | grep -q AArch64; then
  run=(qemu-aarch64 -L /usr/aarch64-linux-gnu)
  prefix=aarch64-linux-gnu-
fi
stripped=$(mktemp)
trap 'rm -f "$stripped"' EXIT
"${prefix}strip" -o "$stripped" "$program"
echo "binary $program ($(readelf -h "$program" | sed -nE 's/^ *Machine: *//p')):"
echo "  file $(stat -c %s "$program") B, stripped $(stat -c %s "$stripped") B"
"${prefix}size" "$program" | sed 's/^/  /'
"${run[@]}" "$footprint" --db "$blob" "$@"
