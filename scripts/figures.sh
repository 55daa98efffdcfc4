#!/usr/bin/env bash
# Writes the shipped figures of a p2sim binary as JSON, one file per command, so that two
# builds can be compared to the last bit: scripts/figures.sh BIN DIR, then
# diff -r DIR_A DIR_B (the timing and version fields are dropped).
# Usage: scripts/figures.sh [--quick] BIN OUTDIR
set -euo pipefail
quick=0
if [[ "${1:-}" == "--quick" ]]; then quick=1; shift; fi
bin=$(realpath "$1"); out=$(realpath -m "$2")
cd "$(dirname "$0")/.."
mkdir -p "$out"
D=data/measured/battery_panasonic_18650pf
I=data/measured/vehicle_bmw_i3_tum_realdriving
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fig() { # name, args...
  local name=$1; shift
  if "$bin" "$@" --json >"$tmp/o.json" 2>"$tmp/e.txt"; then
    python3 -c 'import json,sys
d=json.load(open(sys.argv[1]))
def strip(x):
    if isinstance(x,dict): return {k:strip(v) for k,v in x.items() if k not in ("timing","elapsed_s","version","wall_s")}
    if isinstance(x,list): return [strip(v) for v in x]
    return x
json.dump(strip(d),open(sys.argv[2],"w"),indent=1,sort_keys=True)' "$tmp/o.json" "$out/$name.json"
  else
    { echo "exit $?"; cat "$tmp/e.txt"; } >"$out/$name.err"
  fi
}
fig run_udds run
fig run_hwfet_cs run --cycle hwfet --mode cs --soc-init 25
fig run_us06 run --cycle us06
fig run_wltc3b run --cycle wltc_3b
fig run_stock run --vehicle wsu_p2_stock
fig run_engine_only run --mode engine-only
fig run_ev_us06 run --mode ev --cycle us06
fig run_i3_trip run --cycle $I/TripA04.csv.gz --map bmw_i3_tum --vehicle bmw_i3
fig run_i3 run --vehicle bmw_i3
fig run_i3_us06 run --vehicle bmw_i3 --cycle us06
fig bench_ess_us06 bench ess --data $D/pan18650pf_25C_us06.csv.gz --map panasonic_18650pf
fig bench_ess_0C bench ess --data $D/pan18650pf_0C_us06.csv.gz --map panasonic_18650pf
fig bench_edrive_A04 bench edrive --data $I/TripA04.csv.gz --map bmw_i3_tum
fig validate_edrive_A01 validate edrive --data $I/TripA01.csv.gz --map bmw_i3_tum
if [[ $quick == 0 ]]; then
  fig identify_25C identify ess --hppc $D/pan18650pf_25C_hppc.csv.gz --ocv $D/pan18650pf_25C_c20_ocv.csv --map panasonic_18650pf --model rc2
  fig diagnose_ess_us06 diagnose ess --data $D/pan18650pf_25C_us06.csv.gz --map panasonic_18650pf
  fig diagnose_edrive_A04 diagnose edrive --data $I/TripA04.csv.gz --map bmw_i3_tum
fi
ls "$out" | wc -l
