#!/bin/bash
# The shipped weights of one task, from nothing: HRM demos on train objects -> point samples -> IL -> DT.
#   bash scripts/train_weights.sh OpenCabinetDoor-v0
# Every stage resumes or overwrites its own outputs; demos/ and runs/ stay out of git, weights/ is committed.
# Sizes and iteration counts are chosen for a 2-core CPU (see README, "Learned policies"); on a GPU raise
# ITERS/DT_ITERS and the widths.
set -euo pipefail
ENV_ID=${1:?usage: train_weights.sh ENV_ID}
source "$(dirname "$0")/_common.sh"
DEMOS=${DEMOS:-50}
NOISE=${NOISE:-0.0}
WORKERS=${WORKERS:-2}
ITERS=${ITERS:-3000}
DT_ITERS=${DT_ITERS:-1000}
SEED=${SEED:-0}
LOOKAHEAD=${LOOKAHEAD:-3}  # steps; see README "Finger labels ahead"
OUT=demos/$ENV_ID

$PY tools/generate_demos.py --env "$ENV_ID" --episodes "$DEMOS" --noise "$NOISE" --workers "$WORKERS" --out "$OUT"
$PY tools/generate_demos.py --env "$ENV_ID" --convert --workers "$WORKERS" --out "$OUT"
$PY tools/train_il.py --data "$OUT/samples.h5" --name "${SHORT}_il_s${SEED}.pt" --run-dir "runs/${SHORT}_il_s${SEED}" \
    --seed "$SEED" --iters "$ITERS" --batch 32 --train-points 600 --lr 1e-3 --embed 32 --width 64 --eval-every 250 \
    --frame robot --no-state-velocities --finger-lookahead "$LOOKAHEAD"
$PY tools/train_dt.py --data "$OUT/samples.h5" --il "${SHORT}_il_s${SEED}.pt" --name "${SHORT}_dt_s${SEED}.pt" \
    --run-dir "runs/${SHORT}_dt_s${SEED}" --seed "$SEED" --iters "$DT_ITERS" --batch 4 --train-points 600 --lr 3e-4 \
    --context 8 --eval-every 100 --finger-lookahead "$LOOKAHEAD"
