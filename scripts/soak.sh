#!/usr/bin/env bash
# Soak test of the live chain: the IS-900 emulator on a pty -> `sparsecap run` (VMC to a local
# port, BVH recording) for MINUTES (default 30). Fails (non-zero exit) on a crash, on memory
# growth (resident set sampled from /proc every 5 s: after the first minute, or the first
# fifth of a short run, it may not grow by more than SOAK_RSS_GROWTH_KB, default 1024), or on
# any frame not accounted for: received = before calibration + reconstructed, every received
# frame streamed, every reconstructed frame recorded, and the take reads back with as many
# frames. Prints a summary. CI runs `scripts/soak.sh 2` after the release tests.
# Usage: scripts/soak.sh [MINUTES]   Environment: BUILD_DIR (default build/release).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/live-common.sh
minutes=${1:-30}
build=${BUILD_DIR:-${BUILD_ROOT:-build}/release}
growth_limit_kb=${SOAK_RSS_GROWTH_KB:-1024}
seconds=$(( minutes * 60 ))
live_build "$build"
live_start "$build"
echo "soak: ${minutes} min, $LIVE_MOTION"

"$build/sparsecap" run --db "$LIVE_DB" --port "$work/is900" --vmc 127.0.0.1:$(( 40000 + RANDOM % 1000 )) \
  --record "$work/take.bvh" --seconds "$seconds" --status off --no-mlock >"$work/run.log" 2>&1 &
daemon=$!; pids+=("$daemon")
sleep 0.3
"$build/tools/sparsecap-tool" sim-is900 --clip "$LIVE_CLIP" --link "$work/is900" --seed 5 --tpose-hold 3 \
  >"$work/sim.log" 2>&1 &
emulator=$!; pids+=("$emulator")

warmup=$(( seconds / 5 < 60 ? seconds / 5 : 60 ))
start=$(date +%s)
baseline_kb=""; peak_kb=0; samples=0
while kill -0 "$daemon" 2>/dev/null; do
  rss_kb=$(awk '/^VmRSS:/ { print $2 }' "/proc/$daemon/status" 2>/dev/null || true)
  if [ -n "$rss_kb" ]; then
    if [ $(( $(date +%s) - start )) -ge "$warmup" ]; then
      [ -n "$baseline_kb" ] || baseline_kb=$rss_kb
      [ "$rss_kb" -le "$peak_kb" ] || peak_kb=$rss_kb
      samples=$(( samples + 1 ))
    fi
  fi
  sleep 5
done
status=0; wait "$daemon" || status=$?
kill "$emulator" 2>/dev/null || true; wait "$emulator" 2>/dev/null || true  # it prints its totals at exit
failures=()
[ "$status" -eq 0 ] || failures+=("the daemon exited with status $status")
summary=$(grep "summary:" "$work/run.log" || true)
[ -n "$summary" ] || failures+=("no summary (crash?)")
v() { live_summary "$work/run.log" "$1"; }
if [ -n "$summary" ]; then
  received=$(v received); before=$(v before_calibration); reconstructed=$(v reconstructed)
  streamed=$(v streamed); recorded=$(v recorded)
  [ "$received" -gt $(( seconds * 50 )) ] || failures+=("only $received frames received in $seconds s")
  [ "$received" -eq $(( before + reconstructed )) ] || failures+=("received $received != before calibration $before + reconstructed $reconstructed")
  [ "$(v reconstruct_failures)" -eq 0 ] || failures+=("$(v reconstruct_failures) reconstruction failures")
  [ "$streamed" -eq "$received" ] || failures+=("streamed $streamed != received $received")
  [ "$(v stream_errors)" -eq 0 ] || failures+=("$(v stream_errors) VMC send errors")
  [ "$recorded" -eq "$reconstructed" ] || failures+=("recorded $recorded != reconstructed $reconstructed")
  take_frames=$("$build/tools/sparsecap-tool" bvh-info "$work/take.bvh" | awk '/^  frames/ { print $2 }')
  [ "$take_frames" = "$recorded" ] || failures+=("the take reads back $take_frames frames, $recorded recorded")
fi
if [ -z "$baseline_kb" ] || [ "$samples" -lt 2 ]; then
  failures+=("too few memory samples ($samples)")
elif [ $(( peak_kb - baseline_kb )) -gt "$growth_limit_kb" ]; then
  failures+=("resident memory grew from $baseline_kb kB to $peak_kb kB")
fi

echo "soak: $summary"
echo "soak: frames completed by the driver = received + superseded (a newer frame set was already there) = $(( ${received:-0} + $(v superseded || echo 0) ))"
echo "soak: resident memory after warm-up ${baseline_kb:-?} kB, peak ${peak_kb} kB over $samples samples (limit +$growth_limit_kb kB)"
echo "soak: emulator: $(tail -1 "$work/sim.log")"
if [ ${#failures[@]} -gt 0 ]; then
  printf 'soak: FAILED: %s\n' "${failures[@]}"
  exit 1
fi
echo "soak: passed: ${minutes} min, no crash, no memory growth, every frame accounted for"
