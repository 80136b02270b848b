#!/usr/bin/env bash
# Reproduce the paper's experiments at a chosen budget, then write the report.
#   bash reproduce.sh --quick      serve the committed evidence (evidence/, and the paper budget's evidence/paper
#                                  into OUT/paper) in minutes: the report, a fresh evaluation of the final
#                                  policies, a provenance re-run; no training
#   bash reproduce.sh [--standard | --tiny | --paper | --smoke] [--seeds N] [--terrains a,b]
#                     [--variants a,b] [--device D] [--engine batch|warp|auto] [--out DIR] [--no-calibrate]
#                     [--set NAME=VALUE]
#   bash reproduce.sh --plan [--paper ...]   print the plan as one resumable `python -m ecim_ref train ...
#                                  --out DIR --resume` per line, train nothing (GNU parallel, Slurm job arrays)
# --standard (the default) re-creates the evidence set; OUT defaults to results/<budget>
# (results/quick with --quick). Interrupt at will: the same command resumes. Bad input: one
# line `error: ...`, exit 2. The first run sets up ./.venv (scripts/setup_venv.sh); with ECIM_PY set,
# that Python runs it as it is (the tests do this: they install nothing).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
if [ -z "${ECIM_PY:-}" ]; then
    source "$ROOT/scripts/setup_venv.sh"
fi
exec "$ECIM_PY" -c "import sys; from ecim_ref.evidence.reproduce import main; sys.exit(main())" "$@"
