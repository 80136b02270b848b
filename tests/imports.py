"""The ecim_ref modules a file imports, anywhere in it (top level or inside functions), for the layering tests."""
import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "ecim_ref"


def module_name(path: Path) -> str:
    """ecim_ref/evidence/report.py -> 'evidence.report'; ecim_ref/config.py -> 'config'."""
    return ".".join(Path(path).resolve().relative_to(PACKAGE).with_suffix("").parts)


def all_modules() -> dict:
    """{module name: path} of every module of the package (subpackages' __init__ included)."""
    return {module_name(p): p for p in PACKAGE.rglob("*.py")}


def imports(path: Path) -> set:
    """The package modules the file imports ('<dynamic>' for an importlib.import_module call)."""
    known = all_modules()
    here = module_name(path).split(".")[:-1]  # the file's package, below ecim_ref
    out = set()

    def add(parts):
        name = ".".join(parts)
        if name in known:
            out.add(name)
        elif name + ".__init__" in known:
            out.add(name + ".__init__")

    for node in ast.walk(ast.parse(Path(path).read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - (node.level - 1)] if node.level > 1 else list(here)
            elif (node.module or "").split(".")[0] == "ecim_ref":
                base = []
            else:
                continue
            mod = (node.module or "").split(".") if node.module else []
            if not node.level:
                mod = mod[1:]
            target = base + mod
            for a in node.names:  # `from pkg import module` or `from module import name`
                if ".".join(target + [a.name]) in known:
                    add(target + [a.name])
                else:
                    add(target)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("ecim_ref."):
                    add(a.name.split(".")[1:])
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "import_module":
            out.add("<dynamic>")
    out.discard(module_name(path))
    return out
