#!/usr/bin/env bash
# The paper's Fig. 9: steady velocity against the preload spring's compression,
# 0 to 10 mm (0.38 N/mm), prototype settings, forward and backward. Second
# figure: the same with mu 0.36 backward, where the gap grows with the preload.
set -euo pipefail
S=${STICKSLIP:-target/release/stickslip}
OUT=${OUT:-examples/out}
mkdir -p "$OUT" docs/figures
C=friction.spring_compression=0:10e-3:21
"$S" sweep fixtures/prototype.json --param "$C" --set drive.cycles=20 \
  --directions forward,backward --quiet --out "$OUT/fig9.csv"
"$S" plot --sweep "$OUT/fig9.csv" --x friction.spring_compression \
  --title "Fig. 9: velocity against spring compression (prototype, rigid)" --out docs/figures/fig9.svg
"$S" sweep fixtures/prototype.json --param "$C" --set drive.cycles=20 \
  --set friction.mu_static_backward=0.36 --set friction.mu_kinetic_backward=0.36 \
  --directions forward,backward --quiet --out "$OUT/fig9-friction.csv"
"$S" plot --sweep "$OUT/fig9-friction.csv" --x friction.spring_compression \
  --title "Fig. 9, rigid, mu 0.30 forward / 0.36 backward" --out docs/figures/fig9-friction.svg
