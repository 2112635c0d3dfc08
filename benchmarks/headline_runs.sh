#!/usr/bin/env bash
# The headline's training runs: hhrc-train's default (structured PEARL + the non-adaptive SAC beside it)
# and PEARL as in the paper (pearl.variant=paper, 90 iterations, no second SAC), seeds 0-4, in ROOT/<variant>/seed<S>.
#
#     bash benchmarks/headline_runs.sh            # then: python benchmarks/headline.py
#
# The default seed 0 runs alone first: its wall_time_s is the "one default run on 2 cores" timing.
# Then the other default runs (two threads each) and the paper runs (one thread) go side by side.
# A run already finished is kept; one interrupted is resumed (hhrc-train --resume).
set -euo pipefail
ROOT=${ROOT:-runs/headline}
SEEDS=${SEEDS:-"0 1 2 3 4"}
TRAIN=${TRAIN:-hhrc-train}

train() {  # train VARIANT SEED [--set ...]
    local dir="$ROOT/$1/seed$2"; local seed=$2; shift 2
    if [ -f "$dir/summary.json" ]; then return 0; fi
    if [ -f "$dir/state.json" ]; then "$TRAIN" --resume "$dir" --no-progress; return; fi
    "$TRAIN" --seed "$seed" --out "$dir" --no-progress "$@"
}

mkdir -p "$ROOT"
first=${SEEDS%% *}
train default "$first" > "$ROOT/default-first.log" 2>&1
( for s in $SEEDS; do [ "$s" = "$first" ] || train default "$s"; done ) > "$ROOT/default.log" 2>&1 &
# paper PEARL on 90 iterations (30 left it still rising; chosen on validation, docs/training.md 2026-12-25)
( for s in $SEEDS; do train paper "$s" --set pearl.variant=paper --set sac_iterations=0 --set iterations=90; done ) > "$ROOT/paper.log" 2>&1 &
wait
echo "headline runs done in $ROOT"
