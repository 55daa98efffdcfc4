#!/usr/bin/env bash
# The Panasonic 18650PF validation table (docs/STATUS.md): the cell identified from the fit
# files only (the four HPPC logs, 25/10/0/-10 degC, and the 25 degC C/20 OCV test), for each
# model order, replayed through `bench ess` on every drive cycle (all held out: none of them
# is read by the identification). Per cycle and model: whole-cycle voltage RMSE and largest
# error, the RMSE on the rows where the simulated SOC is above 10 %, and the cell
# temperature RMSE.
#
#   scripts/panasonic_table.sh [BIN] [OUT_DIR]
#
# The -10 degC US06 log's chamber channel reads 0 degC while the cell cools to -10 degC in
# the chamber (the bench warns: a cell that only makes heat cannot keep cooling below its
# ambient); its ambient is given as the test's chamber set point, -10 degC.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-target/release/p2sim}
out=${2:-$(mktemp -d)}
mkdir -p "$out"
pan=data/measured/battery_panasonic_18650pf
hppc=()
for t in 25C 10C 0C n10C; do hppc+=(--hppc "$pan/pan18650pf_${t}_hppc.csv.gz"); done
# Each variant: its name and the identify options that make it. `rate` is the default fit
# (the polarisation falling with the current where the pulses show it).
variants=(
  "rc1|--model rc1 --linear-polarization"
  "rc2|--model rc2 --linear-polarization"
  "rc2+rate|--model rc2"
  "rc2+rate+capacity(T)|--model rc2 --capacity-over-temperature"
  "rc2+rate, 1190 s relaxation|--model rc2 --relaxation-window-s 1190"
  "rc2+rate+slow|--model rc2 --slow-polarization"
)
models=()
for v in "${variants[@]}"; do
  IFS='|' read -r m opts <<<"$v"
  models+=("$m")
  # shellcheck disable=SC2086
  "$bin" identify ess "${hppc[@]}" --ocv "$pan/pan18650pf_25C_c20_ocv.csv" \
    --map panasonic_18650pf $opts --out "$out/cell_$m.json" >/dev/null
done
cycles=(
  "25 degC US06|25C_us06|"
  "25 degC HWFET|25C_hwfet|"
  "25 degC LA92|25C_la92|"
  "10 degC US06|10C_us06|"
  "0 degC US06|0C_us06|"
  "-10 degC US06|n10C_us06|--const ambient_temp=-10"
  "-20 degC rising US06|n20C_trise_us06|"
)
rows="$out/rows.tsv"
: >"$rows"
for c in "${cycles[@]}"; do
  IFS='|' read -r name file extra <<<"$c"
  for m in "${models[@]}"; do
    # shellcheck disable=SC2086
    "$bin" bench ess --data "$pan/pan18650pf_$file.csv.gz" --map panasonic_18650pf \
      --params "$out/cell_$m.json" $extra --out "$out/sim.csv" --json 2>/dev/null >"$out/bench.json"
    python3 - "$name" "$m" "$pan/pan18650pf_$file.csv.gz" "$out/sim.csv" "$out/bench.json" >>"$rows" <<'PY'
import bisect, csv, gzip, json, math, sys
name, model, log, sim, bench = sys.argv[1:]
b = json.load(open(bench))
sig = {s["signal"]: s["metrics"] for s in b["signals"]} if isinstance(b["signals"], list) else b["signals"]
v, t = sig["battery_voltage"], sig.get("battery_temp", {})
st, sv, ss = [], [], []
for r in csv.DictReader(open(sim)):
    st.append(float(r["time[s]"])); sv.append(float(r["battery_voltage[V]"])); ss.append(float(r["battery_soc[%]"]))
def at(xs, x):
    k = min(max(bisect.bisect_left(st, x), 1), len(st) - 1)
    w = (x - st[k - 1]) / (st[k] - st[k - 1]) if st[k] > st[k - 1] else 0.0
    w = min(max(w, 0.0), 1.0)
    return xs[k - 1] + w * (xs[k] - xs[k - 1])
se, n = 0.0, 0
for r in csv.DictReader(gzip.open(log, "rt")):
    x, meas = float(r["time_s"]), float(r["voltage_V"])
    if math.isfinite(meas) and at(ss, x) > 10.0:
        se += (at(sv, x) - meas) ** 2; n += 1
above = 1000 * math.sqrt(se / n) if n else float("nan")
print(f"{name}\t{model}\t{1000 * v['rmse']:.1f}\t{1000 * v['max_abs']:.0f}\t{above:.1f}\t{t.get('rmse', float('nan')):.2f}")
PY
  done
done
python3 - "$rows" <<'PY'
import sys
rows = [l.rstrip("\n").split("\t") for l in open(sys.argv[1])]
models = []
for r in rows:
    if r[1] not in models:
        models.append(r[1])
head = "| cycle | " + " | ".join(f"{m}: RMSE / max / RMSE above 10 % SOC, mV / temperature RMSE, K" for m in models) + " |"
print(head)
print("|---|" + "---|" * len(models))
names = []
for r in rows:
    if r[0] not in names:
        names.append(r[0])
for n in names:
    cells = []
    for m in models:
        r = next(x for x in rows if x[0] == n and x[1] == m)
        cells.append(f"{r[2]} / {r[3]} / {r[4]} / {r[5]}")
    print(f"| {n} | " + " | ".join(cells) + " |")
PY
