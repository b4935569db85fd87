#!/usr/bin/env bash
# Instructions per frame of the reconstruction pipeline, per stage, counted by valgrind's
# callgrind (deterministic: the same on a loaded machine). Runs `sparsecap-tool bench --callgrind`
# under callgrind with instrumentation only around the measured frames, and a profile dump
# before every clock read: Reconstructor::step() reads the clock at each stage boundary, so
# dump i of a frame holds exactly one stage. Prints instructions per frame per stage.
# Usage: scripts/frame-instructions.sh [--tool PATH] [--json FILE] [BENCH OPTIONS...]
#   BENCH OPTIONS go to `sparsecap-tool bench` (default: --methods kcca --k 8 --frames 200 and
#   the 1M-pose database; give --db BLOB or --sizes N for another). One method and one k.
# Environment: none. Needs valgrind.
set -euo pipefail
cd "$(dirname "$0")/.."

tool=build-rel/tools/sparsecap-tool
json=""
args=()
while [ $# -gt 0 ]; do
  case $1 in
    --tool) tool=$2; shift 2 ;;
    --json) json=$2; shift 2 ;;
    *) args+=("$1"); shift ;;
  esac
done
has() { local a; for a in "${args[@]}"; do [ "$a" = "$1" ] && return 0; done; return 1; }
has --methods || args+=(--methods kcca)
has --k || args+=(--k 8)
has --frames || args+=(--frames 200)
has --db || has --sizes || args+=(--sizes 1000000)
value_of() { local i; for ((i = 0; i + 1 < ${#args[@]}; i++)); do [ "${args[$i]}" != "$1" ] || echo "${args[$((i + 1))]}"; done; }
frames=$(value_of --frames)

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The clock reads of step(): std::chrono::steady_clock::now (libstdc++).
valgrind --tool=callgrind --instr-atstart=no --dump-before='std::chrono::_V2::steady_clock::now*' \
  --callgrind-out-file="$work/cg" "$tool" bench --callgrind "${args[@]}" >"$work/stdout" 2>"$work/stderr" ||
  { cat "$work/stdout" "$work/stderr"; echo "frame-instructions.sh: the bench failed under valgrind" >&2; exit 1; }
grep -E "^bench: .*poses;" "$work/stdout" || true
db_poses=$(sed -nE 's/^bench: .*: ([0-9]+) poses;.*/\1/p' "$work/stdout" | head -1)
method=$(value_of --methods)
k=$(value_of --k)

# Each dump file: "part: N" and "totals: INSTRUCTIONS". Parts 1..14*frames come from the clock
# reads (14 a frame); the last part is the program's end (after the window: nothing).
for f in "$work"/cg.*; do
  awk '/^part:/ {p = $2} /^desc: Trigger: Program termination/ {end = 1} /^totals:/ {t = $2}
       END {print p, t, end ? 1 : 0}' "$f"
done | sort -n >"$work/parts"
awk -v frames="$frames" -v method="$method" -v k="$k" -v db="${db_poses:-0}" -v json="$json" '
  $3 == 1 { tail += $2; next }
  { n++; seg = ($1 - 1) % 14; cost[seg] += $2 }
  END {
    if (n != 14 * frames) {
      printf "frame-instructions.sh: %d stage dumps for %d frames, expected 14 a frame: step()'"'"'s clock reads changed\n", n, frames > "/dev/stderr"
      exit 1
    }
    # Segment i of a frame runs from clock read i to read i+1 (see Reconstructor::step):
    # 1 sensor histories, 2 features, 4 kNN, 6 local model, 8 pose, 10 temporal filter, 12 IK;
    # 0 (between frames), 3, 5, 7, 9, 11 (timer bookkeeping) and 13 (output copy) are "other".
    name[1] = "input"; name[2] = "features"; name[4] = "knn"; name[6] = "model"; name[8] = "pose"
    name[10] = "filter"; name[12] = "ik"
    other = tail
    for (s = 0; s < 14; s++) { total += cost[s]; if (!(s in name)) other += cost[s] }
    total += tail
    printf "\ninstructions per frame (callgrind), method %s, k %s, %s poses, %d frames\n", method, k, db, frames
    printf "%-10s %14s %8s\n", "stage", "instructions", "share"
    order = "1 2 4 6 8 10 12"
    split(order, idx, " ")
    for (i = 1; i <= 7; i++) { s = idx[i]; printf "%-10s %14.0f %7.1f%%\n", name[s], cost[s] / frames, 100 * cost[s] / total }
    printf "%-10s %14.0f %7.1f%%\n", "other", other / frames, 100 * other / total
    printf "%-10s %14.0f %7.1f%%\n", "frame", total / frames, 100
    if (json != "") {
      printf "[\n" > json
      for (i = 1; i <= 7; i++) {
        s = idx[i]
        printf "  {\"stage\": \"%s\", \"method\": \"%s\", \"db_poses\": %s, \"k\": %s, \"p50_us\": null, \"p99_us\": null, \"max_us\": null, \"instructions\": %.0f},\n", name[s], method, db, k, cost[s] / frames > json
      }
      printf "  {\"stage\": \"other\", \"method\": \"%s\", \"db_poses\": %s, \"k\": %s, \"p50_us\": null, \"p99_us\": null, \"max_us\": null, \"instructions\": %.0f},\n", method, db, k, other / frames > json
      printf "  {\"stage\": \"frame\", \"method\": \"%s\", \"db_poses\": %s, \"k\": %s, \"p50_us\": null, \"p99_us\": null, \"max_us\": null, \"instructions\": %.0f}\n]\n", method, db, k, total / frames > json
    }
  }' "$work/parts"
