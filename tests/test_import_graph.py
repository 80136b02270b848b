"""The package has no import cycle, not even through imports inside functions, and its folders are its
layers: the reference (ecim_ref/) imports nothing of the evidence pipeline (evidence/), the media
(media/) or the tools (tools/); only the command line (__main__) reaches into them, each command lazily."""

from imports import all_modules, imports

REFERENCE_ALGORITHM = ("ppo", "entropy", "smooth", "intrinsic", "metrics")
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
