#!/usr/bin/env bash
# Issue 44: a campaign killed twice (its coordinator and a worker with SIGKILL after 90 s, then
# the whole farm 50 s later), resumed to its end, and each of its runs compared with the same
# run made alone (`gaitfarm compare`). Four optimizers, two seeds, 200 evaluations each; about
# ten minutes on two cores. Needs sqlite3 and bc.
#
#   bench/scripts/campaign-kill-resume.sh OUT_DIR
set -uo pipefail
g=${GAITFARM:-target/release/gaitfarm}
out=${1:?usage: bench/scripts/campaign-kill-resume.sh OUT_DIR}
if [ -e "$out" ]; then echo "$out exists: give a new OUT_DIR" >&2; exit 1; fi
mkdir -p "$out"
cat > "$out/medium.json" <<JSON
{"name": "medium", "set": {"budget": 200, "robustness": false},
 "grid": {"optimizer": ["ga", "cmaes", "policy-gradient", "hill-climber"], "seed": [1, 2]}}
JSON
start=$(date +%s)
$g campaign "$out/medium.json" --dir "$out/campaign" --simulation worker --no-report --json --listen tcp/127.0.0.1:7481 > "$out/first.jsonl" 2> "$out/first.log" &
farm=$!
sleep 90
count() { for f in "$out"/campaign/*/run.sqlite; do sqlite3 "$f" "select count(*) from evaluations"; done | paste -sd+ | bc; }
c=$(cat "$out/campaign/logs/coordinator.pid"); w=$(cat "$out/campaign/logs/worker-0.pid")
echo "at $(( $(date +%s) - start )) s: $(count) evaluations stored; SIGKILL coordinator $c and worker-0 $w"
kill -9 "$c" "$w"
sleep 1
for p in $c $w; do if [ -e /proc/$p ] && ! grep -q ') Z ' /proc/$p/stat; then echo "pid $p still alive"; fi; done
sleep 50
echo "restarted: coordinator $(cat "$out/campaign/logs/coordinator.pid"), worker-0 $(cat "$out/campaign/logs/worker-0.pid")"
echo "at $(( $(date +%s) - start )) s: $(count) evaluations stored; SIGKILL the campaign's farm $farm"
kill -9 "$farm"
sleep 5
$g campaign --resume --dir "$out/campaign" --simulation worker --no-report --json --listen tcp/127.0.0.1:7481 > "$out/resumed.jsonl" 2> "$out/resumed.log"
rc=$?
echo "resumed to its end at $(( $(date +%s) - start )) s: $(count) evaluations, rc $rc"
for run in $(ls "$out/campaign" | grep seed); do
  $g farm --config "$out/campaign/$run/config.json" --run-dir "$out/alone/$run" --simulation worker --no-report --json --listen tcp/127.0.0.1:7482 > /dev/null 2>&1
done
$g compare "$out/campaign" "$out/alone"
echo "compare rc $?; total $(( $(date +%s) - start )) s"
