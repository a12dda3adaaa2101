"""The README's Layout block names every module of the three packages.

Truth: the files on disk (``*.py`` under ``simulator/``, ``diagnostics/`` and ``service/``)
and the Layout block as written. A module is named when its file name (``limits.py``)
stands in the block's section of its folder (``api/`` for ``service/api/limits.py``); a
folder the block names inside that section (``routes/``, ``migrations/``) names every
module below it. Package faces (``__init__.py``, ``__main__.py``) need no line.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("plaindata", "aotkernels", "simulator", "diagnostics", "service")


def layout_sections() -> dict[str, str]:
    """Folder path (``service/api``) → the text of its section of the Layout block."""
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Layout\s+```\n(.*?)```", text, re.S)
    assert block, "README.md has no Layout block"
    sections: dict[str, list[str]] = {}
    top = current = ""
    for line in block.group(1).splitlines():
        m = re.match(r"^(\s{0,2})([A-Za-z_][\w-]*/)", line)
        if m and len(m.group(1)) == 0:
            top = current = m.group(2).rstrip("/")
        elif m and len(m.group(1)) == 2 and top:
            current = f"{top}/{m.group(2).rstrip('/')}"
        sections.setdefault(current, []).append(line)
    return {k: "\n".join(v) for k, v in sections.items()}


def modules() -> list[Path]:
    out = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            if path.name in ("__init__.py", "__main__.py") or "__pycache__" in path.parts:
                continue
            out.append(path.relative_to(ROOT))
    return out


def named(module: Path, sections: dict[str, str]) -> bool:
    parts = module.parts
    # the deepest section that holds this module's folder
    for depth in range(len(parts) - 1, 0, -1):
        key = "/".join(parts[:depth])
        if key in sections:
            text = sections[key]
            words = set(re.findall(r"[\w.-]+/?", text))
            below = parts[depth:]
            return below[-1] in words or any(f"{p}/" in words for p in below[:-1])
    return False


def test_the_block_has_the_three_packages() -> None:
    sections = layout_sections()
    assert all(pkg in sections for pkg in PACKAGES)


@pytest.mark.parametrize("module", modules(), ids=str)
def test_module_named_in_layout(module: Path) -> None:
    assert named(module, layout_sections()), f"README.md's Layout names no {module}"
