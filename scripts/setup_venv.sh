#!/usr/bin/env bash
# Create ./.venv and install ecim_ref into it, idempotently.
# Sourced by tests/run.sh and reproduce.sh; needs only python3 and pip. Installs the package with
# the extras these two need: test (pytest, ruff) and report (matplotlib, for the report's figures).
# torch is pinned to 2.13.0 here (a CPU build lies on the project's machines)
# and MuJoCo to 4.2.0, the build the evidence runs use: height-field contact
# differs between 4.1.0 and 4.2.0 (docs/determinism.md). The package itself
# only asks for ranges, so other machines may differ.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${ECIM_VENV:-$ROOT/.venv}"
PY="$VENV/bin/python"
STAMP="$VENV/.ecim_ref_installed"
if [ ! -x "$PY" ]; then
    python3 -m venv "$VENV"
fi
MUJOCO_VERSION="${ECIM_MUJOCO_VERSION:-4.2.0}"
want="$(cat "$ROOT/pyproject.toml" | cksum) mujoco==$MUJOCO_VERSION"
LOG="$VENV/install.log"
pip_quiet() {  # pip's chatter goes to $LOG; shown only if the install fails
    if ! "$PY" -m pip install -q "$@" >>"$LOG" 2>&1; then
        echo "setup_venv: 'pip install $*' failed; last lines of $LOG:" >&2
        tail -n 20 "$LOG" >&2
        exit 1
    fi
}
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$want" ]; then
    echo "setting up $VENV (first run only; log: $LOG) ..." >&2
    pip_quiet --upgrade pip
    if ! "$PY" -c "import torch" >/dev/null 2>&1; then
        pip_quiet "torch==${ECIM_TORCH_VERSION:-2.13.0}"
    fi
    pip_quiet -e "$ROOT[test,report]"  # the tests, and the figures of reproduce.sh's report
    if [ "$("$PY" -c "import mujoco; print(mujoco.__version__)")" != "$MUJOCO_VERSION" ]; then
        pip_quiet "mujoco==$MUJOCO_VERSION" "mujoco-core==$MUJOCO_VERSION"
    fi
    echo "$want" > "$STAMP"
fi
export ECIM_PY="$PY"
