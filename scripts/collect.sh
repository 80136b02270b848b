#!/usr/bin/env bash
# Copy what is committed of a results tree into evidence/: per run folder (one holding config.json)
# config.json, metrics.csv, eval.csv, timing.csv and the slim policy.pt of a finished run, or the
# checkpoint.pt of a partial one (so that it resumes); sweep tables (sweep.csv/json/md) as they are.
#   bash scripts/collect.sh SRC DST      e.g. results/sweep evidence/sweep
set -euo pipefail
SRC="${1:?usage: collect.sh SRC DST}"; DST="${2:?usage: collect.sh SRC DST}"
[ -d "$SRC" ] || { echo "error: no folder $SRC" >&2; exit 2; }
mkdir -p "$DST"; DST="$(cd "$DST" && pwd)"
cd "$SRC"
find . -name config.json -printf '%h\n' | sort | while read -r run; do
  mkdir -p "$DST/$run"
  for f in config.json metrics.csv eval.csv timing.csv; do
    [ -f "$run/$f" ] && cp "$run/$f" "$DST/$run/$f"
  done
  if [ -f "$run/policy.pt" ]; then
    cp "$run/policy.pt" "$DST/$run/"; rm -f "$DST/$run/checkpoint.pt"
  elif [ -f "$run/checkpoint.pt" ]; then
    cp "$run/checkpoint.pt" "$DST/$run/"
  fi
  echo "$run: $(($(wc -l < "$run/metrics.csv") - 1)) iterations$([ -f "$run/policy.pt" ] && echo ', final policy' || echo ', checkpoint')"
done
find . -maxdepth 2 \( -name 'sweep.csv' -o -name 'sweep.json' -o -name 'sweep.md' \) -printf '%h\n' | sort -u | \
  while read -r d; do mkdir -p "$DST/$d"; cp "$d"/sweep.* "$DST/$d/"; done
