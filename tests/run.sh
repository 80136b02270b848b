#!/usr/bin/env bash
# The test command: sets up ./.venv (idempotent) and runs the suite.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$ROOT/scripts/setup_venv.sh"
cd "$ROOT"
exec "$ECIM_PY" -m pytest "$@"
