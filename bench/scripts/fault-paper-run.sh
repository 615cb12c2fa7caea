#!/usr/bin/env bash
# The paper-scale farm (seed 5: 55 evaluations, three workers) with one child killed, or frozen
# for 40 s, once 10 evaluations are shown; prints the exit status, the wall time, the stored
# evaluations (rows and distinct jobs) and the restarts. docs/reliability.md has the figures.
#   bench/scripts/fault-paper-run.sh DIR PORT CHILD kill|freeze
# CHILD is a name of RUN/logs/NAME.pid: router, coordinator, robot-sim, worker-0 ...
set -euo pipefail
dir=$1 port=$2 child=$3 fault=$4
cd "$(dirname "$0")/../.."
rm -rf "$dir" && mkdir -p "$dir"
start=$(date +%s.%N)
./target/release/gaitfarm farm --seed 5 --run-dir "$dir/run" --listen "tcp/127.0.0.1:$port" > "$dir/out.txt" 2>&1 &
farm=$!
until [ "$(grep -c '^gen ' "$dir/out.txt")" -ge 10 ]; do sleep 0.1; done
pid=$(cat "$dir/run/logs/$child.pid")
case $fault in
  kill) kill -KILL "$pid" ;;
  freeze) kill -STOP "$pid"; sleep 40; kill -CONT "$pid" ;;
  *) echo "fault must be kill or freeze" >&2; exit 2 ;;
esac
rc=0; wait $farm || rc=$?
end=$(date +%s.%N)
stored=$(python3 -c "import sqlite3; c = sqlite3.connect('$dir/run/run.sqlite'); print(*c.execute('select count(*), count(distinct job_id) from evaluations').fetchone())")
echo "$child $fault: exit $rc, wall $(echo "$end - $start" | bc) s, evaluations (rows, distinct jobs): $stored; $(grep 'children restarted' "$dir/out.txt")"
