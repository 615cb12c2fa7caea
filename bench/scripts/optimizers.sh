#!/usr/bin/env bash
# Issue 27: the optimizers side by side on one farm, one course and one budget. Each optimizer
# evolves SEEDS seeds on BUDGET evaluations (robots simulated inside the workers, the fastest
# farm); a run already finished in DIR is kept, a stopped one resumed. Then the learning curves
# of every run in one figure (DIR/report), and each run's best sets and the known gait raced
# again on fresh seeds, per optimizer.
#
#   bench/scripts/optimizers.sh [DIR] [SEEDS] [BUDGET] [OPTIMIZERS]
#   defaults: runs/optimizers 5 500 "ga cmaes policy-gradient hill-climber"; ROBUSTNESS=off in
#   the environment evaluates every job on the nominal robot
#
# On two cores the whole of it took 50 minutes on machine B and 30 on machine D
# (docs/benchmarks.md, "The evolution and the optimizers").
set -euo pipefail
gaitfarm=${GAITFARM:-target/release/gaitfarm}
dir=${1:-runs/optimizers}
seeds=${2:-5}
budget=${3:-500}
read -r -a optimizers <<< "${4:-ga cmaes policy-gradient hill-climber}"
robustness=()
if [ -n "${ROBUSTNESS:-}" ]; then robustness=(--robustness "$ROBUSTNESS"); fi
mkdir -p "$dir"
for seed in $(seq 1 "$seeds"); do
    for optimizer in "${optimizers[@]}"; do
        run="$dir/$optimizer-seed$seed"
        if [ -e "$run/best-forward.json" ]; then
            continue
        elif [ -e "$run/run.sqlite" ]; then
            "$gaitfarm" farm --resume --run-dir "$run" --simulation worker --no-report --json >> "$run.jsonl"
        else
            "$gaitfarm" farm --optimizer "$optimizer" --budget "$budget" --seed "$seed" --run-dir "$run" \
                "${robustness[@]}" --simulation worker --no-report --json > "$run.jsonl"
        fi
        echo "$run: $(tail -n 2 "$run.jsonl" | head -n 1 | cut -c 1-160)"
    done
done
"$gaitfarm" report --out "$dir/report" "$dir"/*-seed*/
for optimizer in "${optimizers[@]}"; do
    echo "== $optimizer"
    "$gaitfarm" bench reevaluate "$dir/$optimizer"-seed*/
done | tee "$dir/reevaluate.txt"
