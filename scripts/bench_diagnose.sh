#!/usr/bin/env bash
# Times `p2sim diagnose` (a benchmark, not a test): a 30-minute and a 1-hour closed-loop
# vehicle log made by the model itself with a hidden extra accessory current, and the longest
# Panasonic drive-cycle log (LA92, 140,875 rows) and US06. Prints the wall time, the verdict, the first
# cause and the stage times (`timing` of --json) of each.
#
#   scripts/bench_diagnose.sh [BIN] [OUT_DIR]
#
# BIN defaults to target/release/p2sim; run two binaries one after the other in one batch to
# compare them (this machine's speed varies from run to run).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-target/release/p2sim}
out=${2:-$(mktemp -d)}
mkdir -p "$out"
# The vehicle logs, 10 Hz, with the DC/DC drawing 6 A where the bench's reference draws 3 A:
# WLTC class 3b (1800 s) electric only; twice (3600 s) charge depleting, the pack running
# down from 95 % to the charge-sustaining target and the engine taking over (electric only,
# the pack would be empty before the end).
"$bin" run --cycle wltc_3b --mode ev --soc-init 95 --set acc.hv_current_A=6 --out "$out/wltc_30min.csv" >/dev/null
"$bin" run --cycle wltc_3b --repeat 2 --mode cd --soc-init 95 --set acc.hv_current_A=6 --out "$out/wltc_60min.csv" >/dev/null
pan=data/measured/battery_panasonic_18650pf
cases=(
  "vehicle 30 min|vehicle --mode ev --data $out/wltc_30min.csv"
  "vehicle 60 min|vehicle --mode cd --data $out/wltc_60min.csv"
  "panasonic LA92|ess --data $pan/pan18650pf_25C_la92.csv.gz --map panasonic_18650pf --params data/params/panasonic_18650pf_25C_rc2.json"
  "panasonic US06|ess --data $pan/pan18650pf_25C_us06.csv.gz --map panasonic_18650pf --params data/params/panasonic_18650pf_25C_rc2.json"
)
for c in "${cases[@]}"; do
  name=${c%%|*}
  args=${c#*|}
  start=$(date +%s.%N)
  # shellcheck disable=SC2086
  "$bin" diagnose $args --json >"$out/diag.json"
  end=$(date +%s.%N)
  python3 - "$name" "$start" "$end" "$out/diag.json" <<'PY'
import json, sys
name, t0, t1, path = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
d = json.load(open(path))
c = d["causes"][0] if d.get("causes") else {}
timing = d.get("timing", {})
stages = ", ".join(f"{k[:-2]} {v:.1f}" for k, v in timing.items() if k != "total_s")
print(f"{name:<16} {t1 - t0:7.1f} s  {d['verdict']:<28} first {c.get('key', c.get('id', '-'))} "
      f"({c.get('gain_percent', 0):.1f} %)  simulations {d.get('evaluations')}  stages: {stages or '-'}")
PY
done
