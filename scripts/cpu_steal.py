"""How much of the CPU the host takes away: the steal time of /proc/stat, sampled beside a training.

    python scripts/cpu_steal.py [--interval 60] [--samples 0] [--out steal.csv]

On a virtual machine the hypervisor may run other guests on this machine's cores; the kernel counts
that time as "steal". A training slowed by it shows longer iterations in its timing.csv with nothing
else running here, so the wall times of two runs compare only with their steal time beside them. Each
sample is one CSV row: the UTC time and the shares (%) of steal, user and idle time over the interval
before it, summed over all cores. `--samples 0` samples until killed. Linux only.
"""
from __future__ import annotations

import sys
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from ecim_ref.run_folder import STAT_FIELDS as FIELDS, cpu_times  # noqa: E402  (the training's timing.csv reads it too)
STAT = Path("/proc/stat")


def shares(before: dict[str, int], after: dict[str, int]) -> dict[str, float]:
    """% of all CPU time between two samples spent in steal, user and idle."""
    d = {k: after[k] - before[k] for k in FIELDS}
    total = sum(d.values())
    return {k: (100.0 * d[k] / total if total else float("nan")) for k in ("steal", "user", "idle")}


def main(argv=None) -> int:
    from ecim_ref.arguments import OneLineParser, positive_float

    p = OneLineParser(description=__doc__.splitlines()[0])
    p.add_argument("--interval", type=positive_float, default=60.0, help="seconds between samples")
    p.add_argument("--samples", type=int, default=0, help="how many rows (0: until killed)")
    p.add_argument("--out", type=Path, default=None, help="CSV file to append to (default: stdout)")
    a = p.parse_args(argv)
    if a.samples < 0:
        p.error("argument --samples: must be >= 0")
    if not STAT.exists():
        p.error("/proc/stat is not here: steal time is read from it (Linux only)")
    header = a.out is None or not a.out.exists() or a.out.stat().st_size == 0
    try:
        out = open(a.out, "a") if a.out else sys.stdout
    except OSError as e:
        p.error(f"argument --out: cannot append to {a.out}: {e.strerror}")
    if header:
        print("utc,steal_pct,user_pct,idle_pct", file=out, flush=True)
    prev, n = cpu_times(STAT.read_text().splitlines()[0]), 0
    try:
        while a.samples == 0 or n < a.samples:
            time.sleep(a.interval)
            cur = cpu_times(STAT.read_text().splitlines()[0])
            s = shares(prev, cur)
            now = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
            print(f"{now},{s['steal']:.1f},{s['user']:.1f},{s['idle']:.1f}", file=out, flush=True)
            prev, n = cur, n + 1
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
