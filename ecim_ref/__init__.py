"""ecim_ref: a reference implementation of ECIM (Entropy-Controlled Intrinsic
Motivation RL) for ANYmal C locomotion, on a vectorised MuJoCo simulation.

Modules map one-to-one to the paper's sections; see PAPER_NOTES.md.

One process-wide setting, made here because it must precede torch's import:
torch's OpenMP threads spin for 300,000 iterations after every parallel
operation by default (GNU OpenMP), and the MuJoCo batch threads that step the
physics next lose a core to them (measured: physics 5 % slower right after
the task's torch operations). GOMP_SPINCOUNT=10000 removes that and leaves
learning as fast (`python -m ecim_ref bench env`, PAPER_NOTES.md). A value
already in the environment wins; it has no effect if torch was imported first.
"""

import os

os.environ.setdefault("GOMP_SPINCOUNT", "10000")

__version__ = "0.1.0"
