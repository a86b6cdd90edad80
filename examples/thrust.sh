#!/usr/bin/env bash
# Load curves and stall forces: Table 1 and the prototype (rigid), then the
# prototype with the spring compressed 10 mm and 30 mm (its full length).
set -euo pipefail
S=${STICKSLIP:-target/release/stickslip}
OUT=${OUT:-examples/out}
mkdir -p "$OUT" docs/figures
"$S" thrust --points 41 --directions forward,backward --out "$OUT/thrust-table1.csv"
"$S" plot --thrust "$OUT/thrust-table1.csv" \
  --title "load curve, Table 1 (rigid, 1 kHz, 150 V)" --out docs/figures/thrust-table1.svg
"$S" thrust fixtures/prototype.json --points 41 --directions forward,backward --out "$OUT/thrust-prototype.csv"
"$S" plot --thrust "$OUT/thrust-prototype.csv" \
  --title "load curve, prototype (rigid, 1 kHz, 90 V)" --out docs/figures/thrust-prototype.svg
"$S" thrust fixtures/prototype.json --set friction.spring_compression=0.01 \
  --out "$OUT/thrust-prototype-10mm.csv"
"$S" plot --thrust "$OUT/thrust-prototype-10mm.csv" \
  --title "load curve, prototype, spring compressed 10 mm" --out docs/figures/thrust-prototype-10mm.svg
"$S" thrust fixtures/prototype.json --set friction.spring_compression=0.03 \
  --points 5 --out "$OUT/thrust-prototype-30mm.csv"
