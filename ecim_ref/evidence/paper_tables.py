"""The paper's Tables 1, 2 and 3-9 as data, transcribed from its .tex.

Paper section
-------------
Table 1 (Sec. 4.1, PPO hyper-parameters), Table 2 (Sec. 4.3, ECIM over PPO
by terrain group), Tables 3-7 (Sec. 4.4, per-terrain results of PPO, ECIM and
the three ablations), Table 8 (Attribution Gain, eq. (26)) and Table 9
(cross-terrain Std). Data only: `paper_audit.py` recomputes the derived
numbers from them and `report.py` prints them beside ours.

What the paper leaves open and what we chose
--------------------------------------------
* Values are kept as the printed strings (Tables 2, 3-9), so the number of
  printed digits, and thus the rounding a check allows, is not lost; Table 1
  as numbers.
* Column order is TERRAINS (config.PAPER_TERRAINS, the one definition), the
  order of the paper's tables. Table 2's
  Complex cell is a printed range, stored as (lo, hi) with each end's sign
  (the .tex prints "-27.6--29.4").
* Table 8's bold entries (the "strongest" module per metric) are kept apart
  in TABLE8_BOLD; the groups of Table 2's footnote (config.TERRAIN_GROUPS)
  as column indices in GROUPS.
* tests/evidence/test_paper_audit.py checks every cell against the .tex
  (arXiv 2512.06486), so a transcription error fails a test.

References
----------
Gong et al., ECIM paper, Tables 1-9 (arXiv 2512.06486).
"""
from __future__ import annotations

from ecim_ref.config import PAPER_TERRAINS as TERRAINS
from ecim_ref.config import TERRAIN_GROUPS

METRICS = ("steps", "pitch", "acc", "torque")
GROUPS = {g: tuple(TERRAINS.index(t) for t in ts) for g, ts in TERRAIN_GROUPS.items()}  # Table 2 footnote, as columns

# Tables 3-7 (PPO = Table 3, ECIM = 4, minus AECPOM/MCRF/IMDEEM = 5/6/7) as printed;
# columns in TERRAINS order.
_TABLES_TEXT = """
PPO               steps  1241.42 1207.90 1389.98 1397.47 1207.59 1372.31
PPO               pitch  0.0862  0.0905  0.0840  0.0967  0.0847  0.0877
PPO               acc    0.0697  0.0871  0.0874  0.0762  0.0760  0.0649
PPO               torque 0.1020  0.0930  0.0827  0.1151  0.1010  0.1116
ECIM              steps  876.45  839.21  836.39  838.03  871.97  859.18
ECIM              pitch  0.0536  0.0520  0.0546  0.0540  0.0511  0.0584
ECIM              acc    0.0593  0.0572  0.0571  0.0562  0.0574  0.0532
ECIM              torque 0.0612  0.0669  0.0720  0.0679  0.0788  0.0608
ECIM_minus_AECPOM steps  1095.56 1049.01 1045.49 1047.53 1089.96 1073.98
ECIM_minus_AECPOM pitch  0.0552  0.0536  0.0562  0.0557  0.0526  0.0602
ECIM_minus_AECPOM acc    0.0610  0.0589  0.0588  0.0579  0.0591  0.0548
ECIM_minus_AECPOM torque 0.0630  0.0689  0.0742  0.0699  0.0811  0.0626
ECIM_minus_MCRF   steps  942.38  915.67  912.45  918.21  950.73  936.50
ECIM_minus_MCRF   pitch  0.0618  0.0589  0.0621  0.0615  0.0592  0.0665
ECIM_minus_MCRF   acc    0.0635  0.0612  0.0610  0.0598  0.0619  0.0573
ECIM_minus_MCRF   torque 0.0648  0.0701  0.0758  0.0715  0.0829  0.0642
ECIM_minus_IMDEEM steps  903.15  878.44  875.22  880.99  908.66  894.33
ECIM_minus_IMDEEM pitch  0.0563  0.0541  0.0568  0.0562  0.0534  0.0610
ECIM_minus_IMDEEM acc    0.0602  0.0581  0.0579  0.0570  0.0583  0.0540
ECIM_minus_IMDEEM torque 0.0785  0.0832  0.0891  0.0854  0.0963  0.0772
"""
TABLES: dict = {}  # variant -> metric -> tuple of printed strings
for _line in _TABLES_TEXT.strip().splitlines():
    _v, _m, *_vals = _line.split()
    TABLES.setdefault(_v, {})[_m] = tuple(_vals)
del _line, _v, _m, _vals
# Table 8 (strings keep the printed digits): module -> metric -> AG.
_T8 = ("reward", "steps", "pitch", "acc", "torque")
TABLE8 = {
    "AECPOM": dict(zip(_T8, ("+1.1008", "-213.3833", "-0.0016", "-0.0017", "-0.0020"))),
    "MCRF": dict(zip(_T8, ("+0.7048", "-75.7850", "-0.0077", "-0.0040", "-0.0036"))),
    "IMDEEM": dict(zip(_T8, ("+0.3832", "-36.5933", "-0.0024", "-0.0008", "-0.0170"))),
}
TABLE8_BOLD = {"reward": "AECPOM", "steps": "AECPOM", "pitch": "MCRF", "acc": "MCRF",
               "torque": "IMDEEM"}
# Table 9: variant -> metric -> Std over the six terrains.
TABLE9 = {
    "PPO": {"steps": "84.8851", "pitch": "0.0043", "acc": "0.0083", "torque": "0.0109", "reward": "2.1232"},
    "ECIM": {"steps": "16.5145", "pitch": "0.0023", "acc": "0.0018", "torque": "0.0062", "reward": "0.5518"},
    "ECIM_minus_AECPOM": {"steps": "20.6435", "pitch": "0.0024", "acc": "0.0019", "torque": "0.0064", "reward": "0.5242"},
    "ECIM_minus_MCRF": {"steps": "14.5766", "pitch": "0.0025", "acc": "0.0019", "torque": "0.0064", "reward": "0.5247"},
    "ECIM_minus_IMDEEM": {"steps": "12.7346", "pitch": "0.0024", "acc": "0.0019", "torque": "0.0065", "reward": "0.4922"},
}
# Table 2: ECIM over PPO, % change; complex is a printed range (lo, hi).
TABLE2 = {
    "reward": {"simple": "+10.5", "medium": "+4.3", "complex": ("+11.1", "+11.8"), "overall": "+8.6"},
    "pitch": {"simple": "-25.2", "medium": "-23.1", "complex": ("-27.6", "-29.4"), "overall": "-26.3"},
    "joint_acc": {"simple": "-20.3", "medium": "-24.7", "complex": ("-28.9", "-32.4"), "overall": "-26.6"},
    "torque": {"simple": "-11.3", "medium": "-14.8", "complex": ("-17.2", "-20.0"), "overall": "-15.8"},
}
TABLE2_SOURCE = {"pitch": "pitch", "joint_acc": "acc", "torque": "torque"}  # -> Tables 3-4 row
TABLE1 = {"batch": 98304, "minibatch": 24576, "epochs": 5, "clip": 0.2,
          "discount": 0.01, "gae_discount": 0.99, "desired_kl": 0.01, "n_envs": 2048}
