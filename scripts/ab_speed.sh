#!/usr/bin/env bash
# A/B speed of two p2sim binaries on the closed-loop job `run --repeat REPEAT` (wsu_p2, UDDS,
# recording off), alternating A and B on one core within one batch, so that the machine's
# drift hits both alike.
#
#   scripts/ab_speed.sh BIN_A BIN_B [PAIRS] [REPEAT]
#
# Prints each pair's user CPU times, then per binary the best and median steps per second and
# the ratio B/A of the medians of the pairwise ratios.
set -euo pipefail
a=$1; b=$2; pairs=${3:-10}; repeat=${4:-10}
if [[ ! -x /usr/bin/time ]]; then
    echo "error: /usr/bin/time (GNU time) is needed" >&2
    exit 1
fi
steps=$("$a" run --repeat "$repeat" --json | sed -n 's/.*"steps": *\([0-9]*\).*/\1/p')
steps_b=$("$b" run --repeat "$repeat" --json | sed -n 's/.*"steps": *\([0-9]*\).*/\1/p')
if [[ -z "$steps" || "$steps" != "$steps_b" ]]; then
    echo "error: the binaries run different step counts ($steps, $steps_b)" >&2
    exit 1
fi
cpu() { { /usr/bin/time -f "%U" taskset -c 0 "$1" run --repeat "$repeat" >/dev/null; } 2>&1 | tail -1; }
ta=(); tb=()
for ((k = 1; k <= pairs; k++)); do
    if (( k % 2 )); then x=$(cpu "$a"); y=$(cpu "$b"); else y=$(cpu "$b"); x=$(cpu "$a"); fi
    ta+=("$x"); tb+=("$y")
    echo "pair $k: A $x s, B $y s"
done
stats() { printf '%s\n' "$@" | sort -g | awk -v s="$steps" '{a[NR]=$1} END {m=(NR%2)?a[(NR+1)/2]:(a[NR/2]+a[NR/2+1])/2; printf "best %.3f s (%.0f steps/s), median %.3f s (%.0f steps/s)", a[1], s/a[1], m, s/m}'; }
echo "A ($a): $(stats "${ta[@]}")"
echo "B ($b): $(stats "${tb[@]}")"
paste <(printf '%s\n' "${ta[@]}") <(printf '%s\n' "${tb[@]}") | awk '{print $2/$1}' | sort -g |
    awk '{r[NR]=$1} END {m=(NR%2)?r[(NR+1)/2]:(r[NR/2]+r[NR/2+1])/2; printf "median time ratio B/A: %.4f (%d pairs, %s steps each)\n", m, NR, "'"$steps"'"}'
