#!/usr/bin/env bash
# The robot link's cost, a build before a change against this one, taking turns: the farm's
# throughput in frames against the in-process ideal (`bench farm`), an evaluation's CPU through
# robot-sim against in one process (`bench eval`), and the step's round trip (`bench
# roundtrip`). docs/benchmarks.md, "The robot link", has the figures (about 20 minutes).
#   bench/scripts/robot-link.sh OUT_DIR BASELINE_BINARY [ROUNDS]
set -euo pipefail
repo="$(cd "$(dirname "$0")/../.." && pwd)"
out="${1:?usage: bench/scripts/robot-link.sh OUT_DIR BASELINE_BINARY [ROUNDS]}"
baseline="${2:?usage: bench/scripts/robot-link.sh OUT_DIR BASELINE_BINARY [ROUNDS]}"
rounds="${3:-3}"
(cd "$repo" && cargo build --release --quiet)
mkdir -p "$out"
# Copies, so that a rebuild meanwhile changes neither side.
cp "$repo/target/release/gaitfarm" "$out/gaitfarm-after"
cp "$baseline" "$out/gaitfarm-before"
cd "$out"
for round in $(seq "$rounds"); do
  for side in before after; do
    echo "== $(date +%T) round $round, $side"
    "./gaitfarm-$side" bench farm --workers 3 > "farm-$side-$round.txt" 2>&1
    "./gaitfarm-$side" bench eval --runs 10 > "eval-$side-$round.txt" 2>&1
  done
done
for side in before after; do "./gaitfarm-$side" bench roundtrip > "roundtrip-$side.txt" 2>&1; done
grep -H "robot-sim  \|worker  " farm-*.txt
grep -H "adds\|CPU 1: +\|\]: +" eval-*.txt
