#!/usr/bin/env bash
# The GPU check: env steps/s of the MuJoCo Warp engine at 1024, 4096 and 8192 robots on flat and
# rough (kernels compiled once per terrain, then timed), the CPU engine beside it for reference,
# then PPO on flat ground at 4096 robots for the minutes that remain (8 minutes in all by default),
# its learning curve written under $OUT.
#
#   pip install -e '.[gpu]'    # mujoco-warp and warp-lang
#   bash scripts/gpu_check.sh  # every figure is printed and written to $OUT (default results/gpu_check)
#
# Settings: GPU_CHECK_SECONDS (total budget, default 470), GPU_CHECK_SIZES, GPU_CHECK_TRAIN_ENVS,
# GPU_CHECK_BUDGET, GPU_CHECK_TRAIN_RESERVE, ECIM_PY (the Python to use). A dry run on Warp's CPU
# device: GPU_CHECK_DEVICE=cpu GPU_CHECK_SIZES=2,4 GPU_CHECK_TRAIN_ENVS=4 GPU_CHECK_BUDGET=smoke
# GPU_CHECK_SECONDS=100 GPU_CHECK_TRAIN_RESERVE=30 ECIM_PY=.venv/bin/python OUT=/tmp/gpu_check bash scripts/gpu_check.sh
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

START=$(date +%s)
export PYTHONUNBUFFERED=1
OUT="${OUT:-$ROOT/results/gpu_check}"
mkdir -p "$OUT"
PY="${ECIM_PY:-python3}"
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
# the whole check ends within GPU_CHECK_SECONDS of START
export GPU_CHECK_DEADLINE=$((START + ${GPU_CHECK_SECONDS:-470}))
"$PY" - "$OUT" <<'EOF' 2>&1 | tee "$OUT/gpu_check.log"
import csv, os, sys, time
from pathlib import Path

import torch

from ecim_ref.tools import bench
from ecim_ref import config as C
from ecim_ref import settings as S
from ecim_ref.env import AnymalEnv
from ecim_ref.evaluate import make_evaluator
from ecim_ref.files import write_csv
from ecim_ref.train import Trainer

out = Path(sys.argv[1])
deadline = float(os.environ["GPU_CHECK_DEADLINE"])
device = os.environ.get("GPU_CHECK_DEVICE", "cuda")
sizes = [int(s) for s in os.environ.get("GPU_CHECK_SIZES", "1024,4096,8192").split(",")]
train_envs = int(os.environ.get("GPU_CHECK_TRAIN_ENVS", "4096"))
reserve = float(os.environ.get("GPU_CHECK_TRAIN_RESERVE", "200"))  # seconds kept for the training
left = lambda: deadline - time.time()  # noqa: E731
import mujoco_warp, warp
print(f"torch {torch.__version__}, warp {warp.__version__}, mujoco_warp {mujoco_warp.__version__}, device {device}"
      + (f" ({torch.cuda.get_device_name()})" if device == "cuda" else ""), flush=True)

# 1. env steps/s: compile once per terrain (a small environment's first steps), then time each size
rows = []
for terrain in ("flat", "rough"):
    t0 = time.perf_counter()
    env = AnymalEnv(terrain, sizes[0], seed=0, device=device, engine="warp")
    env.reset()
    for _ in range(3):  # eager (compiles), graph capture, replay
        env.step(torch.zeros(sizes[0], 12, device=device))
    compile_s = time.perf_counter() - t0
    e = env.engine
    print(f"{terrain}: kernels compiled and graph captured in {compile_s:.1f} s (nconmax {e.nconmax}, njmax "
          f"{e.njmax}, CUDA graph {'on' if e._use_graph else 'off'})", flush=True)
    del env
    for n in sizes:
        if left() < reserve:
            print(f"  {terrain} N={n}: skipped (time)", flush=True)
            continue
        r = bench.bench_env(terrain, n, 2, steps=100, warmup=5, chunks=5, device=device, engine="warp")
        r["compile_s"] = compile_s
        rows.append(r)
        print(f"  {terrain} N={n}: environment {r['env_steps_per_s']:,.0f} env steps/s, raw engine "
              f"{r['raw_physics_steps_per_s']:,.0f} physics steps/s ({r['raw_policy_steps_per_s']:,.0f} policy "
              f"steps/s), env/raw {r['ratio']:.2f}", flush=True)
        if device == "cuda":
            torch.cuda.empty_cache()
if left() > reserve + 20:  # the CPU engine of the same machine, for reference (its 16 cores at most)
    th = min(16, os.cpu_count() or 1)
    r = bench.bench_env("flat", 1024, th, steps=50, warmup=5, chunks=5, device="cpu", engine="batch")
    r["compile_s"] = 0.0
    rows.append(r)
    print(f"  flat N=1024 batch engine, {th} threads: environment {r['env_steps_per_s']:,.0f} env steps/s, "
          f"raw {r['raw_physics_steps_per_s']:,.0f} physics steps/s", flush=True)
write_csv(out / "bench.csv", rows)

# 2. PPO on flat ground at train_envs robots, 24 steps per iteration, the paper's network, until the deadline
run = Path("/tmp/gpu_check_ppo_flat")
budget = os.environ.get("GPU_CHECK_BUDGET", "standard")  # its evaluation: 8 episodes of 20 s
cfg = S.validate(C.TrainConfig(variant="ppo", terrain="flat", budget=budget, seed=1, num_envs=train_envs,
                               iterations=100000, device=device, engine="warp"))
t0 = time.perf_counter()
tr = Trainer(cfg, run)
tr.write_config()
evaluate, eval_s, it_s = make_evaluator(), 30.0, 5.0
print(f"training ppo on flat, {train_envs} robots x 24 steps (setup {time.perf_counter() - t0:.1f} s)", flush=True)
while tr.iteration == 0 or left() > eval_s + it_s + 20:
    row = tr.iterate()
    it_s = tr.timing[-1]["collect_s"] + tr.timing[-1]["learn_s"]
    if tr.iteration % 25 == 0 or tr.iteration == 1:
        t1 = time.perf_counter()
        tr.evals.append(evaluate(tr))
        eval_s = time.perf_counter() - t1
        ev = tr.evals[-1]
        print(f"  it {tr.iteration}: {tr.env_steps / 1e6:.1f}M steps, return {row.get('mean_return', float('nan')):.2f}, "
              f"eval reward {ev['reward']:.3f}, distance {ev['distance']:.2f} m, {it_s:.2f} s/it "
              f"({tr.timing[-1]['total_steps_per_s']:,.0f} steps/s), eval {eval_s:.1f} s", flush=True)
if not tr.evals or tr.evals[-1]["iteration"] != tr.iteration:
    tr.evals.append(evaluate(tr))
tr.save()
tr.save_policy()
dest = out / "ppo_flat"
dest.mkdir(parents=True, exist_ok=True)
for name in ("config.json", "metrics.csv", "eval.csv", "timing.csv", "policy.pt"):
    (dest / name).write_bytes((run / name).read_bytes())
from ecim_ref.evidence.plot import plot_run
plot_run(dest, dest / "learning_curve.png", f"PPO, flat, {train_envs} robots, warp engine on {device}")
ev = tr.evals[-1]
print(f"done: {tr.iteration} iterations, {tr.env_steps:,} env steps in {sum(t['collect_s'] + t['learn_s'] for t in tr.timing):.0f} s "
      f"of training; last evaluation: reward {ev['reward']:.3f}, distance {ev['distance']:.2f} m, falls {ev['falls']}",
      flush=True)
EOF
echo "gpu_check: $(( $(date +%s) - START )) s; files under $OUT"
