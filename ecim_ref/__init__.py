"""ecim_ref: a reference implementation of ECIM (Entropy-Controlled Intrinsic
Motivation RL) for ANYmal C locomotion, on a vectorised MuJoCo simulation.

Modules map one-to-one to the paper's sections; see PAPER_NOTES.md.
"""

__version__ = "0.1.0"
