#!/usr/bin/env bash
# The honest-world figures of the docs (docs/results.md; earlier runs in docs/catching.md): every family with ideal and stereo vision
# (n = 200 each, seed 2), and success against the camera rate on `paper` and `deflect`
# (n = 100 each). JSON files go to ${OUT:-study}/; `catchmap table` makes the tables (the last lines).
set -euo pipefail
OUT=${OUT:-study}
N=${N:-200}
N_FPS=${N_FPS:-100}
mkdir -p "$OUT"
for family in paper wide spin gust deflect late lob; do
  for vision in ideal stereo; do
    catchmap eval --scenario "$family" --n "$N" --seed 2 --vision "$vision" --workers 2 \
      --json "$OUT/$family-$vision.json" > "$OUT/$family-$vision.txt" 2>/dev/null
  done
done
for family in paper deflect; do
  for fps in 1000 500 200 100 60 30; do
    catchmap eval --scenario "$family" --n "$N_FPS" --seed 3 --vision stereo --fps "$fps" \
      --workers 2 --json "$OUT/fps-$family-$fps.json" > "$OUT/fps-$family-$fps.txt" 2>/dev/null
  done
done
catchmap table "$OUT"/{paper,wide,spin,gust,deflect,late,lob}-{ideal,stereo}.json --out "$OUT/families.md"
catchmap table "$OUT"/fps-{paper,deflect}-{1000,500,200,100,60,30}.json --out "$OUT/fps.md"
