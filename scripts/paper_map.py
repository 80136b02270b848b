"""PAPER_NOTES.md's map: every link to a function names its line; this checks and rewrites the lines.

    python scripts/paper_map.py            # rewrite every stale line number in PAPER_NOTES.md
    python scripts/paper_map.py --check    # write nothing; exit 1 naming each stale or unknown entry

An entry is a Markdown link [`ecim_ref/path.py:name`, line N](ecim_ref/path.py#LN): `name` a
function, class or module-level constant of the file, or Class.method. Its line is where the name
is defined (`def`, `class` or the assignment), found in the file's syntax tree; so a reader beside
the paper can open the file at that line, and code moved by an edit moves the line here with one
command. A name the file does not define is an
error, never guessed.
"""
from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NOTES = ROOT / "PAPER_NOTES.md"
ENTRY = re.compile(r"\[`(?P<file>ecim_ref/[\w/]+\.py):(?P<name>[\w.]+)`, line (?P<line>\d+)\]"
                   r"\((?P<path>ecim_ref/[\w/]+\.py)#L(?P<anchor>\d+)\)")


def definitions(path: Path) -> dict:
    """name -> line of every top-level def, class and assignment of the file, and Class.method."""
    out = {}
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out[node.name] = node.lineno
            if isinstance(node, ast.ClassDef):
                for sub in node.body:
                    if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)):
                        out[f"{node.name}.{sub.name}"] = sub.lineno
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for t in (node.targets if isinstance(node, ast.Assign) else [node.target]):
                if isinstance(t, ast.Name):
                    out[t.id] = node.lineno
    return out


def refresh(text: str, root: Path = ROOT) -> tuple[str, list[str]]:
    """`text` with every entry's line set to its definition's, and the problems: entries whose
    text names another file than their link or a name the file does not define."""
    problems, cache = [], {}

    def fix(m):
        path, name = m["path"], m["name"]
        if m["file"] != path:
            problems.append(f"{m['file']}:{name}: its link goes to {path}")
            return m[0]
        if path not in cache:
            cache[path] = definitions(root / path) if (root / path).is_file() else {}
        line = cache[path].get(name)
        if line is None:
            problems.append(f"{path}:{name}: not defined there")
            return m[0]
        return f"[`{path}:{name}`, line {line}]({path}#L{line})"
    return ENTRY.sub(fix, text), problems


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = NOTES.read_text()
    new, problems = refresh(text)
    for p in problems:
        print(f"error: {p}", file=sys.stderr)
    stale = sum(a != b for a, b in zip(ENTRY.findall(text), ENTRY.findall(new)))
    if "--check" in argv:
        if stale:
            print(f"{NOTES.name}: {stale} entries name a stale line; run python scripts/paper_map.py")
        return 1 if stale or problems else 0
    if new != text:
        NOTES.write_text(new)
    print(f"{NOTES.name}: {len(ENTRY.findall(new))} entries, {stale} line numbers rewritten")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
