#!/usr/bin/env bash
# Issue 11's safety campaign: ${N:-1250} throws of each family, off-nominal `stray` balls
# among them, ideal vision (10,000 throws in all). Each family streams to its JSON Lines
# file, so an interrupted campaign resumes with RESUME=--resume. Then
# `catchmap table --safety` tallies crashes, faults and joint-limit margins.
set -euo pipefail
OUT=${OUT:-safety}
N=${N:-1250}
mkdir -p "$OUT"
for family in paper wide spin gust deflect late lob stray; do
  catchmap eval --scenario "$family" --n "$N" --seed 11 --vision ideal --workers 2 \
    --jsonl "$OUT/$family.jsonl" ${RESUME:-} --json "$OUT/$family.json" > "$OUT/$family.txt"
done
catchmap table --safety "$OUT"/*.json
