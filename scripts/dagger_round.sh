#!/bin/bash
# One DAgger round for one task, on top of the weights that scripts/train_weights.sh made:
#   bash scripts/dagger_round.sh OpenCabinetDoor-v0 1 0.3     # round 1, HRM action executed with p=0.3
#   bash scripts/dagger_round.sh OpenCabinetDoor-v0 2 0.0     # round 2, the learner alone drives
# The IL member in $WEIGHTS drives on fresh train levels (6000 + 1000*(round-1) + i) while the HRM labels every
# step; the IL member is fine-tuned on the demos plus every round so far, and the DT is retrained from it.
# Learner rollouts interact with the environment: see README "DAgger" for what that means for the 2021 tracks.
set -euo pipefail
ENV_ID=${1:?usage: dagger_round.sh ENV_ID ROUND BETA}
ROUND=${2:?round number, 1, 2, ...}
BETA=${3:?probability per step that the HRM action is executed}
source "$(dirname "$0")/_common.sh"
EPISODES=${EPISODES:-15}
WORKERS=${WORKERS:-1}
WEIGHTS=${WEIGHTS:-weights}
ITERS=${ITERS:-2000}
DT_ITERS=${DT_ITERS:-1000}
SEED=${SEED:-0}
LOOKAHEAD=${LOOKAHEAD:-3}
IL=${SHORT}_il_s${SEED}.pt

OUT=demos/$ENV_ID-dagger$ROUND
$PY tools/generate_demos.py --env "$ENV_ID" --learner "$WEIGHTS" --beta "$BETA" --level-base $((6000 + 1000 * (ROUND - 1))) \
    --episodes "$EPISODES" --workers "$WORKERS" --out "$OUT"
$PY tools/generate_demos.py --env "$ENV_ID" --convert --workers "$WORKERS" --out "$OUT"
DATA=(demos/$ENV_ID/samples.h5)
for r in $(seq 1 "$ROUND"); do DATA+=(demos/$ENV_ID-dagger$r/samples.h5); done
$PY tools/train_il.py --data "${DATA[@]}" --init "$IL" --name "$IL" --out-dir "$WEIGHTS" \
    --run-dir "runs/${SHORT}_il_s${SEED}_dagger$ROUND" --seed "$SEED" --iters "$ITERS" --batch 32 --train-points 600 \
    --lr 5e-4 --eval-every 250 --finger-lookahead "$LOOKAHEAD"
$PY tools/train_dt.py --data "${DATA[@]}" --il "$IL" --name "${SHORT}_dt_s${SEED}.pt" --out-dir "$WEIGHTS" \
    --run-dir "runs/${SHORT}_dt_s${SEED}_dagger$ROUND" --seed "$SEED" --iters "$DT_ITERS" --batch 4 --train-points 600 \
    --lr 3e-4 --context 8 --eval-every 100 --finger-lookahead "$LOOKAHEAD"
