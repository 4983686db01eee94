#!/usr/bin/env bash
# Regenerates every synthetic log in datasets/ from the axis models in datasets/models/, with the
# exact commands and seeds listed in datasets/README.md. Usage: bash datasets/generate.sh [axisid]
set -euo pipefail
cd "$(dirname "$0")/.."
AXISID=${1:-./build/apps/axisid}
seed=100
for axis in theta4 theta5 theta6; do
  out=datasets/$axis
  mkdir -p "$out"
  m=datasets/models/$axis.json
  # Estimation set: the current-loop protocol (Fig. 10, 10 kHz) and closed-loop velocity steps in
  # both directions (Fig. 8, 1 kHz). Validation set: a closed-loop chirp (other seed, other signal).
  "$AXISID" generate --model "$m" --kind current_steps --duration 0.3 --noise-i 2 \
    --seed $((seed + 1)) --out "$out/estimation_current.csv" --force
  "$AXISID" generate --model "$m" --kind velocity_steps --duration 10 --amplitude 100 \
    --noise-i 2 --seed $((seed + 2)) --out "$out/estimation_velocity.csv" --force
  "$AXISID" generate --model "$m" --kind chirp --duration 8 --amplitude 80 --chirp-f0 0.2 \
    --chirp-f1 4 --noise-i 2 --seed $((seed + 3)) --out "$out/validation_chirp.csv" --force
  seed=$((seed + 10))
done
