#!/usr/bin/env bash
# The staged grid search (Sec. 3.4) on flat ground at the `sweep` budget, seed 1,
# with the evidence set's network; every stage is a resumable `python -m ecim_ref sweep`.
#   bash scripts/sweep_flat.sh OUT [STAGE ...]     (default: every stage, in order)
# Stages: aecpom (beta_max around the default, above PPO's 0.01 included), stall (the first
# default intrinsic weights, ten times the defaults, at beta_max 0.01 and 0.02), ppo (PPO's own entropy
# coefficient, the same tuning effort), imdeem (the intrinsic weights, scaled together), mcrf
# (the smoothness weights, scaled together). The search is coordinate-wise: imdeem and mcrf run at
# stage aecpom's winner, beta_max 0.005 (BEST), so each stage's base point is aecpom's 0.005 run.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="${1:?usage: sweep_flat.sh OUT [STAGE ...]}"; shift || true
STAGES=("$@"); [ ${#STAGES[@]} -eq 0 ] && STAGES=(aecpom stall ppo imdeem mcrf)
PY="${ECIM_PY:-$ROOT/.venv/bin/python}"
NET=(--set ppo.actor_hidden=128,64,32 --set ppo.critic_hidden=128,64,32)
BEST=(--set ecim.beta_max=0.005)
sweep() { (cd "$ROOT" && "$PY" -m ecim_ref sweep --terrain flat --budget sweep --seed 1 "${NET[@]}" "$@"); }
for s in "${STAGES[@]}"; do
  case "$s" in
    aecpom) sweep --grid ecim.beta_max=0.005,0.01,0.02,0.04 --out "$OUT/aecpom" ;;
    stall)  sweep --grid ecim.beta_max=0.01,0.02 --grid eta=0.02 --out "$OUT/stall" ;;
    ppo)    sweep --variant ppo --grid ppo.entropy_coef=0.005,0.01,0.02 --out "$OUT/ppo" ;;
    imdeem) sweep "${BEST[@]}" --grid eta=0,0.0005,0.006 --out "$OUT/imdeem" ;;
    mcrf)   sweep "${BEST[@]}" --grid lambda=0,0.003,0.03 --out "$OUT/mcrf" ;;
    *) echo "unknown stage $s" >&2; exit 2 ;;
  esac
done
