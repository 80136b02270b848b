"""The algorithm modules stand alone: each loads by file path in a fresh
interpreter with only the standard library, numpy and torch, and imports
nothing else (so it can be copied into a notebook or a course)."""

import ast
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
}


@pytest.mark.parametrize("name", sorted(SMOKE))
def test_module_loads_alone_by_path(name):
    code = "\n".join([
        "import sys",
        f"sys.path.insert(0, {str(TESTS)!r})",
        "from conftest import load_module",  # conftest imports only the standard library
        f"m = load_module({str(PACKAGE / name)!r}, 'alone')",
        "bad = [k for k in sys.modules if k.startswith(('ecim_ref', 'mujoco'))]",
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
    assert all(n in sys.stdlib_module_names or n in ("numpy", "torch") for n in names), names
