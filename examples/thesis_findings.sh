#!/usr/bin/env bash
# The two findings of the WSU thesis, reproduced as worked examples of `p2sim diagnose`.
#
# The thesis compared its model with the converted car and found (1) the measured inverter
# current lagging the simulated one, explained by the motor controller's torque ramp of about
# 1500 Nm/s, and (2) too little simulated engine torque, explained by higher drivetrain losses
# in the modified vehicle. Here the "measured" logs come from the reference model with the
# physical effect switched on (the car's logs are not public), and the diagnosis has to name
# the cause from the catalogue and recover its size.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p p2sim
P=./target/release/p2sim
out=${1:-$(mktemp -d)}
mkdir -p "$out"

echo "== 1. Torque ramp of the motor controller (emachine bench) =="
# A CAN log at 10 ms of the car on UDDS whose MCU ramps its torque at 1500 Nm/s.
$P run --cycle udds --set mcu.ext.torque_slew_Nm_per_s=1500 --decimate 1 --out "$out/measured_ramp.csv" > /dev/null
$P diagnose emachine --data "$out/measured_ramp.csv" --write-extended "$out/emachine_extended.json"
# The extended model confirmed on the same log:
$P validate emachine --data "$out/measured_ramp.csv" --topology "$out/emachine_extended.json"

echo "== 2. Higher drivetrain losses in the modified vehicle (vehicle bench) =="
# The car driven engine-only on UDDS with a transmission that loses 6 Nm + 0.02 Nm s/rad more.
$P run --cycle udds --mode engine-only --set trans.ext.spin_loss_a_Nm=6 \
    --set trans.ext.spin_loss_b_Nm_s_per_rad=0.02 --decimate 1 --out "$out/measured_losses.csv" > /dev/null
$P bench vehicle --data "$out/measured_losses.csv"
$P diagnose vehicle --data "$out/measured_losses.csv" --write-extended "$out/vehicle_extended.json"
