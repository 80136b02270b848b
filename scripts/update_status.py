"""Replace evidence/README.md's status table with `scripts/evidence_status.py evidence`'s.

    python scripts/update_status.py

The table is the block from the line starting `| run | state` to the next blank line; a line
`| every other run | not yet run | ... |` closes it.
"""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
readme = ROOT / "evidence" / "README.md"
lines = readme.read_text().split("\n")
start = next(i for i, x in enumerate(lines) if x.startswith("| run | state"))
end = next(i for i in range(start, len(lines)) if not lines[i].startswith("|"))
table = subprocess.run([sys.executable, str(ROOT / "scripts" / "evidence_status.py"), str(ROOT / "evidence")],
                       check=True, capture_output=True, text=True).stdout.rstrip("\n").split("\n")
table.append("| every other run | not yet run | | | | |")
readme.write_text("\n".join(lines[:start] + table + lines[end:]))
print(f"{readme}: {len(table) - 3} runs")
