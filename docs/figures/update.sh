#!/usr/bin/env bash
# Regenerate the README's arm figures: one `trep-pin compare` per arm recipe
# (the resolvers of its compare section), its compare.png copied here.
# Needs the optional extra: pip install -e ".[robots]".  Run from the repository root.
set -euo pipefail
for arm in planar_4r panda ur5 xarm7; do
    .venv/bin/trep-pin compare "recipes/${arm}_pinv_sc.yaml" --out "runs/compare-${arm}_pinv_sc"
    cp "runs/compare-${arm}_pinv_sc/compare.png" "docs/figures/${arm}_compare.png"
done
