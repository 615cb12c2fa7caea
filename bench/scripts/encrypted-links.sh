#!/usr/bin/env bash
# Does a link stall? `bench roundtrip` between peers and as clients of the router, and `bench
# coordinator`, RUNS times over each transport, alternated, each a fresh run; a run that ends
# with an error or outlives its limit counts as stalled. Needs a gaitfarm built with
# `--features tls,quic`. Prints one line per run, then the count of stalls per bench and
# transport. docs/reliability.md, "TLS and QUIC", has the figures.
#   bench/scripts/encrypted-links.sh GAITFARM RUNS OUT_DIR [TRANSPORTS...]
set -uo pipefail
gaitfarm=$1 runs=$2 out=$3
shift 3
if [ $# -gt 0 ]; then transports=("$@"); else transports=(tcp tls quic); fi
mkdir -p "$out"
declare -A stalls total
bench() { # NAME LIMIT_S ARGS...
  local name=$1 limit=$2 transport=$3 run=$4
  shift 4
  local log="$out/$name-$transport-$run.txt"
  if timeout "$limit" "$gaitfarm" bench "$@" --transport "$transport" > "$log" 2>&1; then
    echo "$name $transport run $run: ok: $(grep -E 'frame ready|step right after|sessions|^ *1 ' "$log" | tr -s ' ' | head -3 | tr '\n' ';')"
  else
    echo "$name $transport run $run: STALLED or failed (exit $?): $(grep -iE 'stall|error|no answer' "$log" | head -1)"
    stalls[$name-$transport]=$(( ${stalls[$name-$transport]:-0} + 1 ))
  fi
  total[$name-$transport]=$(( ${total[$name-$transport]:-0} + 1 ))
}
for run in $(seq 1 "$runs"); do
  for transport in "${transports[@]}"; do
    bench peers 120 "$transport" "$run" roundtrip --steps 1500
    bench clients 120 "$transport" "$run" roundtrip --steps 1500 --clients
    bench coordinator 60 "$transport" "$run" coordinator --runs 1 --sessions 1 --jobs 1000
  done
done
echo "stalled or failed, of runs:"
for key in "${!total[@]}"; do echo "  $key: ${stalls[$key]:-0} of ${total[$key]}"; done | sort
