#!/usr/bin/env bash
# Success against each sensing and actuation knob (issue 29; docs/world.md "Realistic
# sensing"): the cameras' calibration error, frame jitter and lens model's error (stereo
# vision), and the
# joints' actuation delay and velocity filter, for `direct` and the strongest rival,
# `intercept`. At each point the other knobs keep their defaults (a real rig's). Each
# command streams to OUT/<study>/<point>/<controller>.jsonl (a rerun continues: --resume;
# a folder from before a change of the camera settings is refused: start a new OUT).
#   OUT=sensing N=40 scripts/studies/sensing_curves.sh
# The seed, by a rule written before its run: the first 8 hex digits of
# SHA-256("catchmap sensing curves, issue 29") as an integer (docs/seeds.md). Seed 7 chose
# the velocity filter's default, so it is not this table's. The lens came after the first
# four studies' run: they are measured with a pinhole's images (--lens-k1 0), as they were
# published; the lens model's error curve has its own seed, the first 8 hex digits of
# SHA-256("catchmap sensing curves, lens distortion, issue 29") (LENS_SEED), the lens at
# its default.
set -euo pipefail
OUT=${OUT:-sensing}
N=${N:-40}
SEED=${SEED:-$(python3 -c 'import hashlib; print(int(hashlib.sha256(b"catchmap sensing curves, issue 29").hexdigest()[:8], 16))')}
LENS_SEED=${LENS_SEED:-$(python3 -c 'import hashlib; print(int(hashlib.sha256(b"catchmap sensing curves, lens distortion, issue 29").hexdigest()[:8], 16))')}
CONTROLLERS=${CONTROLLERS:-direct,intercept}
mkdir -p "$OUT"
run() {  # run STUDY ARGS...: one compare, its table and plot in OUT/STUDY, its JSON beside
  local study=$1 seed=$SEED
  shift
  if [ "$study" = distortion ]; then seed=$LENS_SEED; fi
  catchmap compare --seed "$seed" --controllers "$CONTROLLERS" --n "$N" --resume \
    --out "$OUT/$study" --json "$OUT/$study.json" "$@"
}
run calibration --vision stereo --lens-k1 0 --sweep calibration=0,0.1,0.3,1
run jitter --vision stereo --lens-k1 0 --sweep jitter=0,0.00001,0.0001,0.0005
run delay --vision stereo --lens-k1 0 --sweep delay=0,0.001,0.002,0.005
run filter --vision stereo --lens-k1 0 --sweep filter=180,300,1000,10000
run distortion --vision stereo --sweep distortion=0,0.02,0.1,0.3
