#!/usr/bin/env bash
# Reproduce the paper's experiments at a chosen budget, then write the report.
#   bash reproduce.sh [--quick | --paper | --smoke] [--seeds N] [--terrains a,b]
#                     [--variants a,b] [--device D] [--out DIR] [--no-calibrate]
# Default budget: standard; default OUT: results/<budget>. Interrupt at will:
# the same command resumes. The first run sets up ./.venv (scripts/setup_venv.sh).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$ROOT/scripts/setup_venv.sh"
exec "$ECIM_PY" -m ecim_ref reproduce "$@"
