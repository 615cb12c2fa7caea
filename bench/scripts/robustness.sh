#!/usr/bin/env bash
# Issue 42: robust evaluation against the nominal robot. The paper's GA and CMA-ES evolve five
# seeds each with every job's robot drawn from the robust ranges (`--robustness on`); then the
# best sets of these runs and of the plain runs of bench/scripts/optimizers.sh race on the
# robots at the ranges' ends (`bench transfer`) and again on fresh seeds (`bench reevaluate`).
#
#   bench/scripts/robustness.sh PLAIN_DIR [DIR] [SEEDS] [BUDGET]
#   PLAIN_DIR  the plain runs (optimizers.sh's DIR, with ga-seedN and cmaes-seedN)
#   DIR        where the robust runs go [runs/robust]
set -euo pipefail
gaitfarm=${GAITFARM:-target/release/gaitfarm}
plain=${1:?usage: bench/scripts/robustness.sh PLAIN_DIR [DIR] [SEEDS] [BUDGET]}
dir=${2:-runs/robust}
seeds=${3:-5}
budget=${4:-500}
mkdir -p "$dir"
for seed in $(seq 1 "$seeds"); do
    for optimizer in ga cmaes; do
        run="$dir/$optimizer-seed$seed"
        if [ -e "$run/best-forward.json" ]; then
            continue
        elif [ -e "$run/run.sqlite" ]; then
            "$gaitfarm" farm --resume --run-dir "$run" --simulation worker --no-report --json >> "$run.jsonl"
        else
            "$gaitfarm" farm --optimizer "$optimizer" --budget "$budget" --seed "$seed" --robustness on \
                --run-dir "$run" --simulation worker --no-report --json > "$run.jsonl"
        fi
        echo "$run: $(tail -n 2 "$run.jsonl" | head -n 1 | cut -c 1-160)"
    done
done
for optimizer in ga cmaes; do
    echo "== $optimizer, plain"
    "$gaitfarm" bench transfer "$plain/$optimizer"-seed*/
    echo "== $optimizer, robust"
    "$gaitfarm" bench transfer "$dir/$optimizer"-seed*/
    echo "== $optimizer, robust, raced again on fresh seeds"
    "$gaitfarm" bench reevaluate "$dir/$optimizer"-seed*/
done | tee "$dir/transfer.txt"
