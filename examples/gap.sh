#!/usr/bin/env bash
# The forward/backward velocity gap: which option makes the steady forward and
# backward velocities of the prototype differ, and by how much. Prints a
# markdown table (docs/studies.md quotes it). Every point runs with --settle,
# so the numbers are steady values, not start-up transients.
set -euo pipefail
S=${STICKSLIP:-target/release/stickslip}
OUT=${OUT:-examples/out}
mkdir -p "$OUT"
P=fixtures/prototype.json

# row LABEL FREQUENCY [--set PATH=VALUE ...]: one table row.
row() {
  local label=$1 freq=$2
  shift 2
  local csv="$OUT/gap.csv"
  "$S" response "$P" "$@" --frequency "$freq" --settle \
    --directions forward,backward --out "$csv"
  awk -F, -v label="$label" '
    NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
    $col["direction"] == "forward"  { vf = $col["steady_velocity"]; sf = $col["settled"] }
    $col["direction"] == "backward" { vb = -$col["steady_velocity"]; sb = $col["settled"] }
    END {
      gap = (vf - vb) / vf * 100
      printf "| %s | %.6g | %.6g | %+.3g |%s\n", label, vf * 1e3, vb * 1e3, gap,
        (sf == "true" && sb == "true") ? "" : " not settled"
    }' "$csv"
}

echo "| option (rigid prototype unless stated) | forward v (mm/s) | backward abs(v) (mm/s) | gap % |"
echo "| --- | ---: | ---: | ---: |"
row "none (symmetric friction, 1 kHz)" 1000
row "frequency 100 Hz" 100
row "frequency 20 kHz" 20000
row "rise_fraction 0.05" 1000 --set drive.rise_fraction=0.05
row "rise_fraction 0.2" 1000 --set drive.rise_fraction=0.2
row "compliant, damping_form relative" 1000 --set model=compliant
row "compliant, damping_form elastic" 1000 --set model=compliant --set piezo.damping_form=elastic
row "compliant, 20 kHz" 20000 --set model=compliant
row "compliant elastic, 20 kHz" 20000 --set model=compliant --set piezo.damping_form=elastic
for mub in 0.33 0.36 0.45; do
  row "mu_backward = $mub (static and kinetic)" 1000 \
    --set friction.mu_static_backward=$mub --set friction.mu_kinetic_backward=$mub
done
for c in 0.005 0.01; do
  row "mu_backward = 0.36, spring compression $(awk -v c=$c 'BEGIN{print c*1e3}') mm" 1000 \
    --set friction.mu_static_backward=0.36 --set friction.mu_kinetic_backward=0.36 \
    --set friction.spring_compression=$c
done
row "compliant, mu_backward = 0.36" 1000 --set model=compliant \
  --set friction.mu_static_backward=0.36 --set friction.mu_kinetic_backward=0.36
row "incline 0.1 rad (uphill forward)" 1000 --set environment.incline=0.1
row "incline 0.2 rad (uphill forward)" 1000 --set environment.incline=0.2
row "load 0.01 N (against forward)" 1000 --set environment.load=0.01
row "load 0.05 N, spring compression 10 mm" 1000 --set environment.load=0.05 --set friction.spring_compression=0.01
