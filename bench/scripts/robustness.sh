#!/usr/bin/env bash
# Issue 42: robust evaluation against the nominal robot. The paper's GA and CMA-ES evolve five
# seeds each with every job's robot drawn from the robust ranges (one campaign, whose report
# races their best sets again on fresh seeds); then the best sets of these runs and of the
# plain runs (the campaign bench/campaigns/optimizers.json, or any directory with ga-seedN and
# cmaes-seedN runs) race on the robots at the ranges' ends (`bench transfer`).
#
#   bench/scripts/robustness.sh PLAIN_DIR [DIR] [SEEDS] [BUDGET]
#   PLAIN_DIR  the plain runs (with ga-seedN and cmaes-seedN)
#   DIR        where the robust campaign goes [runs/robust]
set -euo pipefail
gaitfarm=${GAITFARM:-target/release/gaitfarm}
plain=${1:?usage: bench/scripts/robustness.sh PLAIN_DIR [DIR] [SEEDS] [BUDGET]}
dir=${2:-runs/robust}
seeds=${3:-5}
budget=${4:-500}
mkdir -p "$(dirname "$dir")"
campaign=$(mktemp --suffix .json)
seed_list=$(seq -s, 1 "$seeds")
cat > "$campaign" <<JSON
{"name": "robust", "set": {"budget": $budget, "robustness": true},
 "grid": {"optimizer": ["ga", "cmaes"], "seed": [$seed_list]}}
JSON
if [ -e "$dir/campaign.json" ]; then
    "$gaitfarm" campaign --resume --dir "$dir" --simulation worker --json > "$dir.log"
else
    "$gaitfarm" campaign "$campaign" --dir "$dir" --simulation worker --json > "$dir.log"
fi
rm -f "$campaign"
for optimizer in ga cmaes; do
    echo "== $optimizer, plain"
    "$gaitfarm" bench transfer "$plain/$optimizer"-seed*/
    echo "== $optimizer, robust"
    "$gaitfarm" bench transfer "$dir/$optimizer"-seed*/
done | tee "$dir/transfer.txt"
echo "the robust runs raced again on fresh seeds: $dir/report/report.html"
