"""The algorithm modules and terrain.py stand alone: each loads by file path in a fresh
interpreter with only the standard library, numpy and torch (terrain.py MuJoCo too), and imports
nothing else (so it can be copied into a notebook or a course); its docstrings give their reasons
in their own words, and a pointer into the project is named as one ("in ecim_ref: ...")."""

import ast
import re
import subprocess
import sys

import pytest
from conftest import PACKAGE, TESTS

SMOKE = {  # one line that uses each module once loaded as `m`
    "ppo.py": "import torch; assert m.ActorCritic(4, 2).act(torch.zeros(3, 4), torch.Generator())[0].shape == (3, 2)",
    "entropy.py": "assert m.beta_decay(0.0, 0.02, 0.001, 1.0) == 0.02",
    "smooth.py": ("import torch; "
                  "assert float(m.smoothness_loss(torch.tensor(1.0), torch.tensor(2.0), 0.5, 0.25)) == 1.0"),
    "intrinsic.py": ("import torch; torch.manual_seed(0); im = m.IMDEEM(3, 2, batch_size=8); s = torch.randn(4, 2, 3); "
                     "r = im.rewards(s, torch.randn(4, 2, 2), s, torch.zeros(4, 2, dtype=torch.bool)); "
                     "assert r['r_icm'].shape == (4, 2)"),
    "metrics.py": "import numpy as np; assert abs(m.pitch_rms(np.full(10, 0.5)) - 0.5) < 1e-12",
    "terrain.py": ("import numpy as np; t = m.make_terrain('stairs_up', num_rows=2, num_cols=1); "
                   "x, y = t.origins[..., 0].ravel(), t.origins[..., 1].ravel(); "
                   "assert np.allclose(t.height_at(x, y), t.origins[..., 2].ravel()); "
                   "import mujoco; spec = mujoco.MjSpec(); t.add_to_spec(spec); spec.compile()"),
}
PACKAGES = {name: ("numpy", "torch") for name in SMOKE}
PACKAGES["terrain.py"] = ("numpy", "torch", "mujoco")
"""The packages beyond the standard library each copyable module may import."""


@pytest.mark.parametrize("name", sorted(SMOKE))
def test_module_loads_alone_by_path(name):
    forbidden = ("ecim_ref",) + (() if "mujoco" in PACKAGES[name] else ("mujoco",))
    code = "\n".join([
        "import sys",
        f"sys.path.insert(0, {str(TESTS)!r})",
        "from conftest import load_module",  # conftest imports only the standard library
        f"m = load_module({str(PACKAGE / name)!r}, 'alone')",
        f"bad = [k for k in sys.modules if k.startswith({forbidden!r})]",
        "assert not bad, bad",
        SMOKE[name],
        "print('ok')"])
    out = subprocess.run([sys.executable, "-c", code], cwd="/", capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


@pytest.mark.parametrize("name", sorted(SMOKE))
def test_imports_only_stdlib_numpy_torch(name):
    tree = ast.parse((PACKAGE / name).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{name}: no relative imports, it must load alone by path"
    names = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert all(n in sys.stdlib_module_names or n in PACKAGES[name] for n in names), names


def test_terrain_builds_the_terrains_config_names():
    from ecim_ref import config, terrain
    assert terrain.TERRAINS == config.TERRAINS


POINTER = re.compile(r"config\.\w+|PAPER_NOTES(?:\.md)?|(?<!modules/)\b\w+\.py\b|\becim\.\w+|evidence/|anymal/|docs/|tests/")
"""A reference into the project (a module, a config field, a page); rsl_rl's modules/rnd.py is a source's."""


@pytest.mark.parametrize("name", sorted(SMOKE))
def test_a_copied_modules_docstrings_name_a_pointer_into_the_project_as_one(name):
    tree = ast.parse((PACKAGE / name).read_text())
    texts = {n.value.value for n in ast.walk(tree)
             if isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant) and isinstance(n.value.value, str)}
    for text in texts:
        for m in POINTER.finditer(text):
            before = text[max(0, m.start() - 160):m.start()]
            assert "in ecim_ref:" in before, f"{name}: {m.group(0)!r} in {text[max(0, m.start() - 80):m.end()]!r}"
