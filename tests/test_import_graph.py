"""The package has no import cycle, not even through imports inside functions, and its folders are its
layers: the reference (ecim_ref/) imports nothing of the evidence pipeline (evidence/), the media
(media/) or the tools (tools/); only the command line (__main__) reaches into them, each command lazily."""

from imports import all_modules, imports

REFERENCE_ALGORITHM = ("ppo", "entropy", "smooth", "intrinsic", "metrics", "terrain")
"""The modules that stand alone (tests/test_standalone.py loads each by file path)."""


def package_imports() -> dict:
    """{module: set of ecim_ref modules it imports anywhere in its file (relative or absolute)}."""
    return {name: imports(path) for name, path in all_modules().items()}


def find_cycle(graph: dict):
    """One import cycle as a list of modules, or None."""
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == "open":
                return stack[stack.index(d):] + [d]
            if d not in state:
                c = visit(d)
                if c:
                    return c
        stack.pop()
        state[m] = "done"
        return None

    for m in sorted(graph):
        if m not in state:
            c = visit(m)
            if c:
                return c
    return None


def test_no_import_cycle_in_the_package():
    graph = package_imports()
    assert {"env", "task", "engine", "train", "evidence.report"} <= set(graph)
    assert "task" in graph["env"] and "engine" in graph["env"]
    cycle = find_cycle(graph)
    assert cycle is None, " -> ".join(cycle)


def test_the_cycle_finder_finds_one_hidden_in_a_function():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_the_folders_are_the_layers():
    graph = package_imports()
    for name, deps in graph.items():
        if "." in name or name == "__main__":  # a subpackage module, or the command line
            continue
        into = sorted(d for d in deps if "." in d)
        assert not into, f"the reference module {name} imports {into}"
    for name in REFERENCE_ALGORITHM:
        assert graph[name] == set(), (name, graph[name])  # standalone: nothing of the package
    # the evidence pipeline may use the media (the report's gait table) and the reference, never the tools
    for name, deps in graph.items():
        if name.startswith(("evidence.", "media.")):
            assert not any(d.startswith("tools.") for d in deps), (name, deps)


def test_the_layering_test_sees_a_reference_module_reaching_into_a_subpackage(tmp_path, monkeypatch):
    import imports as I
    pkg = tmp_path / "ecim_ref"
    (pkg / "evidence").mkdir(parents=True)
    (pkg / "evidence" / "report.py").write_text("")
    (pkg / "config.py").write_text("def f():\n    from .evidence import report\n")
    monkeypatch.setattr(I, "PACKAGE", pkg)
    assert I.imports(pkg / "config.py") == {"evidence.report"}


REFERENCE_PACKAGES = {"numpy", "torch", "mujoco", "tqdm"}
"""The packages the reference (ecim_ref/*.py) may import beyond the standard library: pyproject's dependencies."""
GPU_ENGINE = {"engine_warp": {"mujoco_warp", "warp"}}
"""The one reference module with an extra of its own (gpu), imported only when `--engine warp` asks for it."""


def third_party(path) -> set:
    """The top-level names of the packages outside the standard library and ecim_ref that a file imports."""
    import ast
    import sys
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level:
            names.add(node.module.split(".")[0])
    return {n for n in names if n not in sys.stdlib_module_names and n != "ecim_ref"}


def test_the_reference_imports_only_numpy_torch_mujoco_and_tqdm():
    for name, path in all_modules().items():
        if "." in name:  # the layers: evidence, media, tools
            continue
        extra = third_party(path) - REFERENCE_PACKAGES - GPU_ENGINE.get(name, set())
        assert not extra, f"the reference module {name} imports {sorted(extra)}"


def test_pyprojects_dependencies_are_the_references_and_every_other_package_is_an_extra():
    import tomllib
    from conftest import ROOT
    from ecim_ref.__main__ import EXTRAS
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    req = {d.split(">")[0].split("=")[0].split("<")[0].strip().replace("-", "_") for d in project["dependencies"]}
    assert req == REFERENCE_PACKAGES
    extras = project["optional-dependencies"]
    pip_name = {"PIL": "pillow", "imageio_ffmpeg": "imageio-ffmpeg", "rsl_rl": "rsl-rl-lib", "mujoco_warp": "mujoco-warp",
                "warp": "warp-lang", "tensordict": "rsl-rl-lib"}  # tensordict comes with rsl-rl-lib
    for module, extra in EXTRAS.items():
        assert any(d.startswith(pip_name.get(module, module)) for d in extras[extra]), (module, extra)
    layers = set().union(*(third_party(p) for n, p in all_modules().items() if "." in n))
    assert layers - REFERENCE_PACKAGES <= set(EXTRAS), sorted(layers - REFERENCE_PACKAGES - set(EXTRAS))


def test_the_reference_imports_with_none_of_the_extras_installed():
    import subprocess
    import sys
    from conftest import ROOT
    from ecim_ref.__main__ import EXTRAS
    mods = [n for n in all_modules() if "." not in n and n not in GPU_ENGINE and n != "__init__"]
    code = "\n".join([
        "import importlib, sys",
        f"for m in {sorted(EXTRAS)!r}: sys.modules[m] = None  # import m now fails, as if it were not installed",
        f"for m in {mods!r}: importlib.import_module('ecim_ref.' + m)",
        "print('ok')"])
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]
