#!/usr/bin/env bash
# More fuzz cases than CI: the fuzz-style property tests of the log reader and column maps
# (data/tests/fuzz.rs), the cycle readers (cycles/tests/fuzz.rs) and topologies, parameters and
# Assembly::build (testbenches/tests/fuzz.rs), each run with P2SIM_FUZZ_CASES cases per property
# (default 20000; `cargo test` runs 256) in a release build.
#
#   scripts/fuzz.sh [TEST BINARY ARGS...]       e.g. scripts/fuzz.sh --nocapture, scripts/fuzz.sh edited
#   P2SIM_FUZZ_CASES=2000 scripts/fuzz.sh
#
# Builds the three test binaries (`cargo test --release -p <crate> --test fuzz --no-run`), then
# runs each from its crate's folder, as `cargo test` does, and prints the time of each run (the
# build is not counted). A failure stops the script; proptest saves the failing case in
# <crate>/tests/fuzz.proptest-regressions, and every later run tries it first.
set -euo pipefail

cases=${P2SIM_FUZZ_CASES:-20000}
if ! [[ "$cases" =~ ^[1-9][0-9]*$ ]]; then
    echo "usage: P2SIM_FUZZ_CASES must be a positive integer, found \"$cases\"" >&2
    exit 2
fi
export P2SIM_FUZZ_CASES=$cases

cd "$(dirname "$0")/.."
root=$(pwd)
packages=(plant-data plant-cycles plant-testbenches)
dirs=(data cycles testbenches)

echo "fuzz: building the test binaries (release)"
bins=()
for p in "${packages[@]}"; do
    bin=$(cargo test --release --quiet -p "$p" --test fuzz --no-run --message-format=json |
        grep '"name":"fuzz"' | sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -n 1)
    if [[ -z "$bin" || ! -x "$bin" ]]; then
        echo "error: no fuzz test binary built for $p" >&2
        exit 1
    fi
    bins+=("$bin")
done

now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", b - a }'; }
times=()
start_all=$(now)
for i in "${!packages[@]}"; do
    echo "fuzz: ${packages[$i]}, $cases cases per property"
    t0=$(now)
    (cd "$root/${dirs[$i]}" && "${bins[$i]}" "$@")
    t1=$(now)
    times+=("$(elapsed "$t0" "$t1")")
    echo "fuzz: ${packages[$i]} took ${times[$i]} s"
done
end_all=$(now)

echo
echo "fuzz: $cases cases per property"
for i in "${!packages[@]}"; do
    printf '  %-20s %8s s\n' "${packages[$i]}" "${times[$i]}"
done
printf '  %-20s %8s s\n' "total" "$(elapsed "$start_all" "$end_all")"
