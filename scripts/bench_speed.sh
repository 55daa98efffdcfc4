#!/usr/bin/env bash
# Speed and memory of the closed-loop P2 model (issue 4): `p2sim run --repeat N` on the default
# vehicle (wsu_p2, UDDS, charge depleting, 0.01 s, recording off), timed on one core.
#
#   scripts/bench_speed.sh [RUNS] [REPEAT]
#
# Builds the release binary, then runs the REPEAT x UDDS job RUNS times (default 10 and 10) and
# prints the user CPU time of each run, the best and median steps per second, and the peak
# resident memory of a 1 x and a REPEAT x run (flat memory: the two should match). A virtual
# machine's speed varies from run to run, so the best of several runs is the figure of the
# machine and the median the figure of the moment.
set -euo pipefail

runs=${1:-10}
repeat=${2:-10}
if ! [[ "$runs" =~ ^[1-9][0-9]*$ && "$repeat" =~ ^[1-9][0-9]*$ ]]; then
    echo "usage: $0 [RUNS] [REPEAT] (positive integers)" >&2
    exit 2
fi
if [[ ! -x /usr/bin/time ]]; then
    echo "error: /usr/bin/time (GNU time) is needed for the CPU time and peak memory" >&2
    exit 1
fi

cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/p2sim
steps=$("$bin" run --repeat "$repeat" --json | sed -n 's/.*"steps": *\([0-9]*\).*/\1/p')
if [[ -z "$steps" ]]; then
    echo "error: no step count in the output of $bin run --json" >&2
    exit 1
fi

times=()
for ((k = 1; k <= runs; k++)); do
    t=$({ /usr/bin/time -f "%U" taskset -c 0 "$bin" run --repeat "$repeat" >/dev/null; } 2>&1 | tail -1)
    times+=("$t")
    echo "run $k: $t s user for $steps steps"
done
sorted=$(printf '%s\n' "${times[@]}" | sort -g)
best=$(echo "$sorted" | head -1)
median=$(echo "$sorted" | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}')
awk -v s="$steps" -v b="$best" -v m="$median" 'BEGIN {
    printf "best:   %.3f s -> %.0f steps/s\nmedian: %.3f s -> %.0f steps/s\n", b, s / b, m, s / m
}'
mem1=$({ /usr/bin/time -f "%M" "$bin" run >/dev/null; } 2>&1 | tail -1)
memn=$({ /usr/bin/time -f "%M" "$bin" run --repeat "$repeat" >/dev/null; } 2>&1 | tail -1)
echo "peak memory: 1 x UDDS $mem1 KB, $repeat x UDDS $memn KB"
