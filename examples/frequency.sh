#!/usr/bin/env bash
# Steady velocity against drive frequency, 100 Hz to 20 kHz (log), prototype
# at 90 V, rigid and compliant model. --settle runs each point until its last
# two steps agree (high frequencies need thousands of cycles).
set -euo pipefail
S=${STICKSLIP:-target/release/stickslip}
OUT=${OUT:-examples/out}
mkdir -p "$OUT" docs/figures
F=100:20000:61:log
"$S" response fixtures/prototype.json --frequency "$F" --settle \
  --directions forward,backward --out "$OUT/frequency.csv"
"$S" plot --response "$OUT/frequency.csv" --x drive.frequency \
  --title "velocity against frequency (prototype, rigid, 90 V)" --out docs/figures/frequency.svg
"$S" response fixtures/prototype.json --set model=compliant --frequency "$F" --settle \
  --directions forward,backward --out "$OUT/frequency-compliant.csv"
"$S" plot --response "$OUT/frequency-compliant.csv" --x drive.frequency \
  --title "velocity against frequency (prototype, compliant, 90 V)" --out docs/figures/frequency-compliant.svg
