#!/usr/bin/env bash
# Every study in turn (docs/studies.md): the figures in docs/figures/, CSVs in examples/out/ (or $OUT).
set -euo pipefail
dir=$(dirname "$0")
for s in fig4 fig8 fig9 frequency voltage thrust gap; do
  echo "== $s" >&2
  "$dir/$s.sh"
done
