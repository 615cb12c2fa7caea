#!/usr/bin/env bash
# Every figure of docs/benchmarks.md that depends on the robot or the course, measured again
# in one go (about 15 minutes on two cores): run it after any change to the physics, the
# walking engine, the camera or the course, then copy the figures into benchmarks.md.
#
# Usage: bench/scripts/measure-robot.sh OUT_DIR [BASELINE_BINARY]
#   OUT_DIR          where the outputs and the runs go (runs/seed-N, runs/cal-*, ...)
#   BASELINE_BINARY  a gaitfarm binary built before the change, for `bench sim` side by side
set -euo pipefail
repo="$(cd "$(dirname "$0")/../.." && pwd)"
out="${1:?usage: bench/scripts/measure-robot.sh OUT_DIR [BASELINE_BINARY]}"
baseline="${2:-}"
(cd "$repo" && cargo build --release --quiet)
gaitfarm="$repo/target/release/gaitfarm"
mkdir -p "$out" && cd "$out"
step() { echo "== $(date +%T) $*"; }

step "real ERS-7 walks on the simulated robot, the fastest of each log and every entry"
"$gaitfarm" bench real-walks > real-walks.txt 2>&1
"$gaitfarm" bench real-walks --curves > real-walks-curves.txt 2>&1
for w in 10.5 12 13.5 15 16.5 18; do "$gaitfarm" bench real-walks --no-load-speed "$w"; done > real-walks-fit.txt 2>&1
for a in 0.002 0.003 0.004 0.005 0.006 0.008 0.01; do "$gaitfarm" bench real-walks --period-sweep --armature "$a"; done \
  > real-walks-armature.txt 2>&1
step "the step-period sweeps: rUNSWift's racing walk, and the known set"
"$gaitfarm" bench real-walks --period-sweep > real-walks-period-sweep.txt 2>&1
"$gaitfarm" bench speeds --period-sweep > speeds-period-sweep.txt 2>&1
step "simulation speed (bench sim), alternated with the baseline when given"
for i in 1 2 3; do
  if [ -n "$baseline" ]; then "$baseline" bench sim > "sim-baseline-$i.txt" 2>&1; fi
  "$gaitfarm" bench sim > "sim-$i.txt" 2>&1
done
step "fidelity, straight and on the course (eight seeds each)"
"$gaitfarm" bench fidelity --course > fidelity.txt 2>&1
step "MuJoCo (skipped without pip's mujoco)"
"$gaitfarm" bench mujoco --rounds 5 > mujoco.txt 2>&1 || true
"$gaitfarm" bench mujoco --rounds 5 --iterations 4 --armature 0 > mujoco-equal.txt 2>&1 || true
step "the evolution over five seeds"
rm -rf runs/seed-*
for s in 1 2 3 4 5; do "$gaitfarm" farm --seed "$s" --run-dir "runs/seed-$s" --no-report > "farm-$s.txt" 2>&1; done
python3 "$repo/bench/scripts/evolution-tables.py" runs/seed-{1,2,3,4,5} > evolution.md
"$gaitfarm" bench reevaluate runs/seed-{1,2,3,4,5} > reevaluate.md 2>&1
step "the vibration term under each reading of z-ddot"
"$gaitfarm" bench vibration --params default --params runs/seed-1/best-forward.json \
  --params runs/seed-3/best-forward.json > vibration.txt 2>&1
step "the speed envelope"
each() { for s in 1 2 3 4 5; do printf -- '--params runs/seed-%s/%s ' "$s" "$1"; done; }
# shellcheck disable=SC2046 # each() gives one word per argument
"$gaitfarm" bench speeds --params default $(each best-forward.json) > speeds-forward.txt 2>&1
# shellcheck disable=SC2046
"$gaitfarm" bench speeds $(each best-backward.json) --params "$repo/bench/data/stance-tall.json" > speeds-backward.txt 2>&1
step "localization, an evaluation's cost, the known gait's fitness"
"$gaitfarm" bench localization > localization.txt 2>&1
"$gaitfarm" bench eval --runs 6 > eval-cost.txt 2>&1
"$gaitfarm" eval --trajectory eval-known.csv > eval-known.txt 2>&1
"$gaitfarm" eval --trajectory eval-reference.csv --substeps 16 --iterations 4 > eval-reference.txt 2>&1
step "the farm's throughput"
"$gaitfarm" bench farm --workers 3 > farm-bench.txt 2>&1
step "calibration and the rectangle"
rm -rf runs/cal-* runs/cross-*
"$gaitfarm" calibrate --run-dir runs/cal-carpet > cal-carpet.txt 2>&1
"$gaitfarm" calibrate --farm --run-dir runs/cal-farm > cal-farm.txt 2>&1
"$gaitfarm" calibrate --surface hard-floor --run-dir runs/cal-hard > cal-hard.txt 2>&1
"$gaitfarm" calibrate --surface hard-floor --from runs/cal-carpet/calibration.json --iterations 0 \
  --run-dir runs/cross-carpet-on-hard > cross-carpet-on-hard.txt 2>&1
"$gaitfarm" calibrate --from runs/cal-hard/calibration.json --iterations 0 \
  --run-dir runs/cross-hard-on-carpet > cross-hard-on-carpet.txt 2>&1
"$gaitfarm" bench rectangle --table runs/cal-carpet/calibration.json > rectangle.txt 2>&1
"$gaitfarm" calibrate --turning-set auto --backward-set runs/seed-4/best-backward.json \
  --run-dir runs/cal-special > cal-special.txt 2>&1
step "the report"
for i in 1 2 3; do /usr/bin/time -f "%e s wall, %U s user" "$gaitfarm" report runs/seed-1 --out "report-$i" > "report-$i.txt" 2>&1; done
step "done: the outputs are in $out"
