# Shared by scripts/demo.sh and scripts/soak.sh (sourced, not run): builds the two programs of
# the live chain and picks the motion the emulator plays and the database the daemon uses.
#   live_build BUILD_DIR          configure (Release) when needed, build sparsecap and sparsecap-tool
#   live_start BUILD_DIR          a scratch folder $work (removed at exit, when the processes in
#                                 $pids are stopped too), then live_prepare BUILD_DIR $work
#   live_prepare BUILD_DIR WORK   sets LIVE_CLIP, LIVE_DB and LIVE_MOTION (a description):
#     with the shared motion capture ($SPARSECAP_SHARED/mocap, default ../shared/mocap), by
#     LIVE_FAMILY (default cmu-daz): cmu-daz: the clip cmu-daz/088/88_11.bvh (test B of the
#     evaluation) and a database of cmu-daz/088/88_0* (which leaves it out); cmu-iclone: the clip
#     cmu-iclone/003/003_01.bvh and a database of every other cmu-iclone subject (cross-subject,
#     calibrated from the synthesised T-pose);
#     without: motion the project makes itself, `sparsecap-tool synth-clip` (a 120 s clip, seed
#     1, baked into the database; a different 60 s clip, seed 2, played).

live_build() {
  local build=$1
  if [ ! -f "$build/build.ninja" ]; then
    cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
  fi
  cmake --build "$build" -j "${LIVE_JOBS:-2}" --target sparsecap sparsecap-tool >/dev/null
}

live_prepare() {
  local build=$1 work=$2 tool=$1/tools/sparsecap-tool mocap=${SPARSECAP_SHARED:-../shared}/mocap
  local family=${LIVE_FAMILY:-cmu-daz}
  if [ -f "$mocap/clips.tsv" ] && [ "$family" = cmu-iclone ]; then
    LIVE_CLIP=$mocap/cmu-iclone/003/003_01.bvh
    LIVE_MOTION="shared clip cmu-iclone/003/003_01.bvh, database cmu-iclone/* without subject 003"
    "$tool" bake -o "$work/db.blob" --manifest "$mocap/clips.tsv" --include 'cmu-iclone/*' --exclude 'cmu-iclone/003/*' >/dev/null 2>&1
  elif [ "$family" != cmu-daz ] && [ "$family" != cmu-iclone ]; then
    echo "LIVE_FAMILY must be cmu-daz or cmu-iclone, not '$family'" >&2
    return 1
  elif [ -f "$mocap/clips.tsv" ]; then
    LIVE_CLIP=$mocap/cmu-daz/088/88_11.bvh
    LIVE_MOTION="shared clip cmu-daz/088/88_11.bvh, database cmu-daz/088/88_0*"
    "$tool" bake -o "$work/db.blob" --manifest "$mocap/clips.tsv" --include 'cmu-daz/088/88_0*' >/dev/null 2>&1
  else
    LIVE_CLIP=$work/synth-play.bvh
    LIVE_MOTION="synthetic motion (no ../shared/mocap): sparsecap-tool synth-clip, database seed 1, played seed 2"
    "$tool" synth-clip -o "$work/synth-db.bvh" --seconds 120 --seed 1 >/dev/null
    "$tool" synth-clip -o "$LIVE_CLIP" --seconds 60 --seed 2 >/dev/null
    "$tool" bake -o "$work/db.blob" --tpose --fps 60 --units cm "$work/synth-db.bvh" >/dev/null 2>&1
  fi
  LIVE_DB=$work/db.blob
}

live_start() {
  work=$(mktemp -d)
  pids=()
  trap live_cleanup EXIT
  live_prepare "$1" "$work"
}

live_cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$work"
}

# The value of key=NUMBER in the daemon's summary line (file $1), or empty.
live_summary() {
  grep -o " $2=[0-9.]*" "$1" | tail -1 | cut -d= -f2
}
