#!/usr/bin/env bash
# The paper-scale farm (seed 5) with an observer on gaitfarm/**: none, one frozen with SIGSTOP
# after its first message for the whole run, or one reading everything; prints the farm's wall
# time. docs/reliability.md has the figures.
#   bench/scripts/observer-cost.sh DIR PORT none|frozen|live
set -euo pipefail
dir=$1 port=$2 mode=$3
cd "$(dirname "$0")/../.."
rm -rf "$dir" && mkdir -p "$dir"
./target/release/gaitfarm farm --seed 5 --run-dir "$dir/run" --listen "tcp/127.0.0.1:$port" > "$dir/out.txt" 2>&1 &
farm=$!
tap=
if [ "$mode" != none ]; then
  sleep 3
  ./target/release/gaitfarm tap 'gaitfarm/**' --connect "tcp/127.0.0.1:$port" > "$dir/tap.txt" 2> "$dir/tap.log" &
  tap=$!
  until [ -s "$dir/tap.txt" ]; do sleep 0.1; done
  [ "$mode" = frozen ] && kill -STOP "$tap"
fi
rc=0; wait $farm || rc=$?
if [ -n "$tap" ]; then kill -CONT "$tap"; kill "$tap"; fi
echo "$mode: exit $rc, $(grep 'finished in' "$dir/out.txt"); the observer saw $(wc -l < "${dir}/tap.txt" 2>/dev/null || echo 0) messages"
