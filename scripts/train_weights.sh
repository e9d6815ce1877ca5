#!/bin/bash
# The shipped weights of one task, from nothing, as its recipe (weights/recipes/<ENV_ID>.json) says:
# HRM demos on train objects (point samples recorded during the rollouts; a set may be of another task with the
# same observations and actions, e.g. drawer demos for a door member) -> each member in recipe order
# (the IL net, then the DT that starts from it) -> weights/ + manifest entries.
#   bash scripts/train_weights.sh ENV_ID        # a registered env id: `python -m spec2021` lists them
# Every stage resumes: demos skip the levels already tried, training continues from runs/<member>/training_state.pt.
# demos/ and runs/ stay out of git; weights/ is committed.
set -euo pipefail
ENV_ID=${1:?usage: train_weights.sh ENV_ID}
source "$(dirname "$0")/_common.sh"
RECIPE=weights/recipes/$ENV_ID.json
WORKERS=${WORKERS:-1}
# WEIGHTS_OUT=DIR writes the members into another folder (its own manifest.json), e.g. to evaluate before shipping.
WEIGHTS_OUT=${WEIGHTS_OUT:-weights}
# DEVICE=auto trains on CUDA where torch sees a GPU, else on the CPU; DEVICE=cpu gives the shipped members' bits.
DEVICE=${DEVICE:-auto}
[ -f "$RECIPE" ] || { echo "no recipe $RECIPE" >&2; exit 1; }

# Each demo set of the recipe (clean HRM demos; DART sets with noise on the executed action), then every member
# on all of their samples (train_policy.py's default --data).
$PY tools/train_policy.py --recipe "$RECIPE" --demo-sets | while read -r demo_args; do
  # shellcheck disable=SC2086  # one argument per word: the recipe's paths hold no spaces
  $PY tools/generate_demos.py $demo_args --workers "$WORKERS" < /dev/null  # demo_args start with the set's --env
done
for member in $($PY -c "import json; print(' '.join(m['file'] for m in json.load(open('$RECIPE'))['members']))"); do
  $PY tools/train_policy.py --recipe "$RECIPE" --member "$member" --out-dir "$WEIGHTS_OUT" \
      --run-dir "runs/${member%.pt}" --resume --device "$DEVICE"
done
