"""List the functions of the packages longer than a limit, and whether a reason stands beside each.

A function counts from its ``def`` line to its last line (``end_lineno - lineno + 1``,
docstring included); a reason is a comment starting ``# Over 80 lines`` right above it
(or above its decorators). Migrations are frozen and left out.

Usage: ``.venv/bin/python scripts/long_functions.py [LIMIT]`` (default 80); exits 1 when
a function over the limit has no reason.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("plaindata", "simulator", "diagnostics", "service")
REASON = "# Over 80 lines"


def long_functions(limit: int) -> list[tuple[int, str, str, bool]]:
    """(lines, place, name, has a reason) of every function over ``limit`` lines, longest first."""
    rows = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            if "migrations" in path.parts:
                continue
            lines = path.read_text().splitlines()
            for node in ast.walk(ast.parse("\n".join(lines))):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    length = (node.end_lineno or node.lineno) - node.lineno + 1
                    if length > limit:
                        first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                        above = first - 2
                        while above >= 0 and lines[above].lstrip().startswith("#") and REASON not in lines[above]:
                            above -= 1
                        reason = above >= 0 and REASON in lines[above]
                        rows.append((length, f"{path.relative_to(ROOT)}:{node.lineno}", node.name, reason))
    return sorted(rows, reverse=True)


def main() -> int:
    limit = int(sys.argv[1]) if len(sys.argv) > 1 else 80
    rows = long_functions(limit)
    for length, place, name, reason in rows:
        print(f"{length:4d}  {place}  {name}{'' if reason else '  (no reason written)'}")
    missing = sum(not r for *_, r in rows)
    print(f"{len(rows)} functions over {limit} lines, {missing} without a reason")
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
