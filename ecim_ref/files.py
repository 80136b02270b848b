"""File I/O of results: atomic writers and the CSV format of run logs.

Every result file of ecim_ref is written through this module, so that a file
is always either the old one or the whole new one (temp file + os.replace),
never half written, and every CSV of a run is read back the same way. It
imports only the standard library: `report`, `plot` and `audit` load without
torch or MuJoCo.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path


def atomic_write_bytes(path: Path, data: bytes, durable: bool = False) -> None:
    """Write a file so that it is either the old or the whole new one: into the temp file .NAME.tmpPID
    beside it, then os.replace. A write that fails (a full disk) removes the temp file and raises,
    the old file untouched; a process killed in between leaves the temp file, never a half-written
    PATH. `durable`: fsync the file before the rename and its folder after, so that the new file also
    survives a power cut (the run files; a few milliseconds each)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            if durable:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)  # no temp file left behind by a failed write
        raise
    if durable:
        try:
            fd = os.open(path.parent, os.O_RDONLY)
        except OSError:
            return
        try:
            os.fsync(fd)
        except OSError:  # a folder that cannot be synced (some filesystems): the rename stands
            pass
        finally:
            os.close(fd)


def atomic_write_text(path: Path, text: str, durable: bool = False) -> None:
    """`atomic_write_bytes` of UTF-8 text."""
    atomic_write_bytes(path, text.encode(), durable)


def write_csv(path: Path, rows: list[dict], durable: bool = False) -> None:
    """Rows with possibly different keys, as one CSV (missing cells empty);
    floats are written with repr, so they read back bit-identical."""
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    atomic_write_text(path, buf.getvalue(), durable)


def read_csv(path: Path) -> list[dict]:
    """The rows of a CSV as dicts of strings (empty cells are '')."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def read_numbers(path: Path) -> list[dict]:
    """The rows of a run's CSV as dicts of floats (an empty or non-numeric cell is NaN); a file that
    cannot be read, or has no rows, is a ValueError naming it."""
    try:
        rows = read_csv(path)
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ValueError(f"cannot read {path}: {e}")
    if not rows:
        raise ValueError(f"{path} has no rows")

    def num(s):
        try:
            return float(s)
        except (TypeError, ValueError):
            return math.nan
    return [{k: num(v) for k, v in r.items() if k is not None} for r in rows]


def write_md_json(out: Path, md: str, rows) -> None:
    """A study's two results: OUT.md (the Markdown table) and OUT.json (its rows), each atomically."""
    out = Path(out)
    atomic_write_text(out.with_suffix(".md"), md)
    atomic_write_text(out.with_suffix(".json"), json.dumps(rows, indent=2) + "\n")
