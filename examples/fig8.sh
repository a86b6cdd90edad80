#!/usr/bin/env bash
# The paper's Fig. 8: steady velocity against the inertial mass m1, 2 to 16 g,
# prototype settings (1 kHz, 90 V), forward and backward. Second figure: the
# compliant model with direction-dependent friction (mu 0.36 backward), one
# option that opens a forward/backward gap (docs/studies.md).
set -euo pipefail
S=${STICKSLIP:-target/release/stickslip}
OUT=${OUT:-examples/out}
mkdir -p "$OUT" docs/figures
M1=masses.m1=2e-3:16e-3:15
"$S" sweep fixtures/prototype.json --param "$M1" --set drive.cycles=20 \
  --directions forward,backward --quiet --out "$OUT/fig8.csv"
"$S" plot --sweep "$OUT/fig8.csv" --x masses.m1 \
  --title "Fig. 8: velocity against m1 (prototype, rigid, 1 kHz, 90 V)" --out docs/figures/fig8.svg
"$S" sweep fixtures/prototype.json --param "$M1" --set drive.cycles=20 \
  --set model=compliant --set friction.mu_static_backward=0.36 --set friction.mu_kinetic_backward=0.36 \
  --directions forward,backward --quiet --out "$OUT/fig8-friction.csv"
"$S" plot --sweep "$OUT/fig8-friction.csv" --x masses.m1 \
  --title "Fig. 8, compliant, mu 0.30 forward / 0.36 backward" --out docs/figures/fig8-friction.svg
