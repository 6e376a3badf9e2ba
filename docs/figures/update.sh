#!/usr/bin/env bash
# Regenerate the README's results tables and arm figures: docs/tables.py runs every TREP-R
# recipe and each arm recipe's compare section, every run checked for convergence, writes the
# tables into README.md and copies each comparison's compare.png here.
# Needs the optional extra: pip install -e ".[robots]".  Run from the repository root.
set -euo pipefail
.venv/bin/python docs/tables.py "$@"
