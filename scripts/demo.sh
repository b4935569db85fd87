#!/usr/bin/env bash
# The README's main command: the live capture chain on this machine. Installs packages, builds,
# starts the IS-900 emulator on a pseudo-terminal playing a motion clip (a shared CMU clip, or
# motion the project makes itself without ../shared: scripts/live-common.sh), runs
# `sparsecap run` against it for a few seconds with a real VMC receiver (liblo's oscdump)
# listening, then prints the rate, the latency and the accuracy against the clip it played,
# and leaves the recorded take.
# The operator's console is served while it runs (its address is printed; open it in a browser)
# and, with chromium, a screenshot of it is saved as build/demo-console.png.
# Usage: scripts/demo.sh   Environment: DEMO_SECONDS (default 10), DEMO_TAKE (default
# build/demo-take.bvh), DEMO_HTTP (the console's address, default 127.0.0.1:8765),
# LIVE_FAMILY (cmu-daz, the default, or cmu-iclone: scripts/live-common.sh),
# SPARSECAP_SKIP_INSTALL=1, BUILD_ROOT (default build/).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/live-common.sh
if [ "${SPARSECAP_SKIP_INSTALL:-0}" != 1 ]; then
  bash scripts/install-deps.sh
fi
build=${BUILD_ROOT:-build}/release
seconds=${DEMO_SECONDS:-10}
take=${DEMO_TAKE:-${BUILD_ROOT:-build}/demo-take.bvh}
http=${DEMO_HTTP:-127.0.0.1:8765}
shot=${BUILD_ROOT:-build}/demo-console.png
live_build "$build"
live_start "$build"
echo "demo: $LIVE_MOTION"

port=$(( 39539 + RANDOM % 1000 ))
oscdump "$port" >"$work/osc.log" 2>&1 & pids+=($!)
# The daemon first: it waits for the port to appear, as it would for a box being switched on.
(sleep 0.3; exec "$build/tools/sparsecap-tool" sim-is900 --clip "$LIVE_CLIP" --link "$work/is900" --seed 11 --arms-down-hold 2 --tpose-hold 3 \
  >"$work/sim.log" 2>&1) & pids+=($!)
echo "demo: the operator's console: http://$http/ (open it while the demo runs; DEMO_SECONDS=300 for longer)"
if [ -x /usr/bin/chromium ] && [ -d tests/browser/node_modules/playwright-core ]; then
  (sleep 1; exec node tests/browser/screenshot.js "http://$http/" "$shot" >"$work/shot.log" 2>&1) & pids+=($!)
fi
"$build/sparsecap" run --db "$LIVE_DB" --port "$work/is900" --vmc "127.0.0.1:$port" --record "$take" \
  --seconds "$seconds" --no-mlock --http "$http" | tee "$work/run.log"
sleep 0.2

echo
echo "demo: rate $(live_summary "$work/run.log" rate_hz) Hz (frame sets received and reconstructed);" \
  "latency (receive -> VMC sent and recorded) mean $(live_summary "$work/run.log" latency_mean_ms) ms," \
  "max $(live_summary "$work/run.log" latency_max_ms) ms"
echo "demo: VMC receiver (oscdump on UDP $port) got $(grep -c '/VMC/Ext/T' "$work/osc.log" || true) bundles," \
  "$(grep -c '"Hips"' "$work/osc.log" || true) poses (a pose takes 2 bundles of at most 1,400 bytes)"
"$build/tools/sparsecap-tool" take-accuracy --clip "$LIVE_CLIP" --take "$take"
if [ -f "$work/shot.log" ]; then echo "demo: console $(cat "$work/shot.log")"; fi
echo "demo: the take is $take ($(live_summary "$work/run.log" recorded) frames; open it in Blender or: $build/tools/sparsecap-tool bvh-info $take)"
