#!/usr/bin/env bash
# The BMW i3 closed-loop vehicle on its own measured trips (docs/STATUS.md): `p2sim run
# --vehicle bmw_i3` drives each trip's logged speed and grade (column map bmw_i3_tum, which
# also brings the trip's ambient temperature), from the trip's first SOC with the cell
# temperature at the ambient (B7); once as shipped and once with the trip's mean measured
# climate power as an accessory load: AirCon Power plus, where the trip logs them, Heater
# Voltage x Heater Current (the HV heater; the B trips). The A trips log no heater voltage or
# current, and their Heating Power CAN cannot be an HV load: on TripA06 (30 degC ambient) it
# averages 5.3 kW, which over the trip is 94 % of all the energy the battery gave out. Battery energy out of the pack,
# SOC change and battery current RMSE against the measured, per trip. TripA01 and TripA03
# are the fit trips of the i3 e-drive parameters; every other trip is held out.
#
#   scripts/i3_trips.sh [BIN] [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-target/release/p2sim}
out=${2:-$(mktemp -d)}
mkdir -p "$out"
dir=data/measured/vehicle_bmw_i3_tum_realdriving
rows="$out/rows.tsv"
: >"$rows"
for trip in TripA01 TripA03 TripA04 TripA06 TripA07 TripB02 TripB33; do
  log="$dir/$trip.csv.gz"
  # TripB02 joins two recordings (data/maps/bmw_i3_tum.json): its derived grade passes the
  # plausible range at the join.
  extra=()
  [ "$trip" = TripB02 ] && extra=(--allow-implausible)
  read -r soc0 climate_w < <(python3 - "$log" <<'PY'
import csv, gzip, sys
rows = list(csv.DictReader(gzip.open(sys.argv[1], "rt")))
def heater(r):
    v, i = r.get("Heater Voltage [V]"), r.get("Heater Current [A]")
    return float(v) * float(i) if v and i else 0.0
p = [1000 * float(r["AirCon Power [kW]"] or 0) + heater(r) for r in rows]
print(rows[0]["SoC [%]"], f"{sum(p) / len(p):.1f}")
PY
)
  for variant in shipped climate; do
    set_acc=()
    [ "$variant" = climate ] && set_acc=(--set "acc.ext.extra_power_W=$climate_w")
    "$bin" run --vehicle bmw_i3 --cycle "$log" --map bmw_i3_tum "${extra[@]}" \
      --soc-init "$soc0" "${set_acc[@]}" \
      --decimate 1 --out "$out/sim.csv" --json >"$out/run.json"
    python3 - "$trip" "$variant" "$climate_w" "$log" "$out/sim.csv" "$out/run.json" >>"$rows" <<'PY'
import bisect, csv, gzip, json, math, sys
trip, variant, climate_w, log, sim, run = sys.argv[1:]
r = json.load(open(run))
st, si, sv, ss = [], [], [], []
for x in csv.DictReader(open(sim)):
    st.append(float(x["time[s]"])); si.append(float(x["battery_current[A]"]))
    sv.append(float(x["battery_voltage[V]"])); ss.append(float(x["battery_soc[%]"]))
def at(xs, t):
    k = min(max(bisect.bisect_left(st, t), 1), len(st) - 1)
    return xs[k]
e_meas = e_sim = 0.0
se, n, prev = 0.0, 0, None
soc = []
for x in csv.DictReader(gzip.open(log, "rt")):
    t, v, i = float(x["Time [s]"]), float(x["Battery Voltage [V]"]), -float(x["Battery Current [A]"])
    soc.append(float(x["SoC [%]"]))
    if prev is not None:
        dt = t - prev[0]
        e_meas += prev[1] * prev[2] * dt
    prev = (t, v, i)
    se += (at(si, t) - i) ** 2; n += 1
for k in range(1, len(st)):
    e_sim += sv[k - 1] * si[k - 1] * (st[k] - st[k - 1])
e_meas /= 3.6e6; e_sim /= 3.6e6
print("\t".join([trip, variant, climate_w, f"{e_meas:.3f}", f"{e_sim:.3f}",
    f"{100 * (e_sim - e_meas) / e_meas:+.1f}", f"{soc[-1] - soc[0]:+.2f}",
    f"{ss[-1] - ss[0]:+.2f}", f"{math.sqrt(se / n):.1f}"]))
PY
  done
done
echo "| trip | climate power, W | measured battery energy, kWh | simulated (shipped / with climate), kWh | energy error (shipped / with climate) | measured SOC change, % | simulated (shipped / with climate), % | current RMSE (shipped / with climate), A |"
echo "|---|---|---|---|---|---|---|---|"
python3 - "$rows" <<'PY'
import sys
rows = [l.rstrip("\n").split("\t") for l in open(sys.argv[1])]
for trip in dict.fromkeys(r[0] for r in rows):
    a = next(r for r in rows if r[0] == trip and r[1] == "shipped")
    b = next(r for r in rows if r[0] == trip and r[1] == "climate")
    fit = " (fit)" if trip in ("TripA01", "TripA03") else ""
    print(f"| {trip}{fit} | {a[2]} | {a[3]} | {a[4]} / {b[4]} | {a[5]} % / {b[5]} % | {a[6]} | {a[7]} / {b[7]} | {a[8]} / {b[8]} |")
PY
