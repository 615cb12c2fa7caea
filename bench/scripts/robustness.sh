#!/usr/bin/env bash
# Issue 42: robust evaluation against the nominal robot. The paper's GA and CMA-ES evolve five
# seeds each with every job's robot drawn from the robust ranges (optimizers.sh with
# ROBUSTNESS=on, which also races their best sets again on fresh seeds); then the best sets of
# these runs and of the plain runs (`ROBUSTNESS=off bench/scripts/optimizers.sh PLAIN_DIR 5 500
# "ga cmaes"`) race on the robots at the ranges' ends (`bench transfer`).
#
#   bench/scripts/robustness.sh PLAIN_DIR [DIR] [SEEDS] [BUDGET]
#   PLAIN_DIR  the plain runs (with ga-seedN and cmaes-seedN)
#   DIR        where the robust runs go [runs/robust]
set -euo pipefail
gaitfarm=${GAITFARM:-target/release/gaitfarm}
plain=${1:?usage: bench/scripts/robustness.sh PLAIN_DIR [DIR] [SEEDS] [BUDGET]}
dir=${2:-runs/robust}
seeds=${3:-5}
budget=${4:-500}
mkdir -p "$(dirname "$dir")"
ROBUSTNESS=on bash "$(dirname "$0")/optimizers.sh" "$dir" "$seeds" "$budget" "ga cmaes" > "$dir.log"
for optimizer in ga cmaes; do
    echo "== $optimizer, plain"
    "$gaitfarm" bench transfer "$plain/$optimizer"-seed*/
    echo "== $optimizer, robust"
    "$gaitfarm" bench transfer "$dir/$optimizer"-seed*/
done | tee "$dir/transfer.txt"
echo "the robust runs raced again on fresh seeds: $dir.log"
