#!/usr/bin/env bash
# Steady velocity against drive amplitude, 0 to 150 V, prototype at 1 kHz,
# and the threshold amplitude (rigid: 0 V in closed form; compliant: bisection).
set -euo pipefail
S=${STICKSLIP:-target/release/stickslip}
OUT=${OUT:-examples/out}
mkdir -p "$OUT" docs/figures
A=0:150:16
"$S" response fixtures/prototype.json --amplitude "$A" --threshold --settle \
  --directions forward,backward --out "$OUT/voltage.csv"
"$S" plot --response "$OUT/voltage.csv" --x drive.amplitude \
  --title "velocity against voltage (prototype, rigid, 1 kHz)" --out docs/figures/voltage.svg
"$S" response fixtures/prototype.json --set model=compliant --amplitude "$A" --threshold --settle \
  --directions forward,backward --out "$OUT/voltage-compliant.csv"
