#!/usr/bin/env bash
# The paper's Fig. 4: Table 1 (the default scenario), three cycles, displacements
# xp, x1, x2 and velocities v1, v2 against time; rigid and compliant model.
set -euo pipefail
S=${STICKSLIP:-target/release/stickslip}
mkdir -p docs/figures
"$S" plot --cycles 0:3 --out docs/figures/fig4-rigid.svg
"$S" plot --cycles 0:3 --set model=compliant --out docs/figures/fig4-compliant.svg
