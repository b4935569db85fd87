#!/usr/bin/env bash
# The README's main command. For now: installs packages, builds the release tree and prints
# what sparsecap-tool bvh-info reads from a shared motion capture clip (default:
# cmu-daz/135/martial_04.bvh). Later issues turn this into the live capture demo.
# Usage: scripts/demo.sh [FILE.bvh...]
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${SPARSECAP_SKIP_INSTALL:-0}" != 1 ]; then
  bash scripts/install-deps.sh
fi
build=${BUILD_ROOT:-build}/release
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j "$(nproc)" --target sparsecap-tool
clips=("$@")
if [ ${#clips[@]} -eq 0 ]; then
  if [ ! -d ../shared/mocap ]; then
    echo "demo.sh: ../shared/mocap not found; pass a BVH file: scripts/demo.sh FILE.bvh" >&2
    exit 1
  fi
  clips=(../shared/mocap/cmu-daz/135/martial_04.bvh)
fi
"$build/tools/sparsecap-tool" bvh-info "${clips[@]}"
