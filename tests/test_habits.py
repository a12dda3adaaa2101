"""Project habits that tools check: the pre-commit hooks run the same linters as ``make lint``.

The hooks are read from ``.pre-commit-config.yaml`` and their commands run here
(pre-commit itself is not a project dependency); the changelog has an
Unreleased section in the Keep a Changelog form.
"""

from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).parents[1]


def _hooks() -> dict[str, dict[str, object]]:
    config = yaml.safe_load((ROOT / ".pre-commit-config.yaml").read_text())
    return {h["id"]: h for repo in config["repos"] for h in repo["hooks"]}


def test_hooks_are_the_make_lint_tools() -> None:
    hooks = _hooks()
    assert set(hooks) == {"ruff", "mypy", "lint-imports"}
    makefile = (ROOT / "Makefile").read_text()
    lint = makefile[makefile.index("\nlint:"):].split("\n\n")[0]
    for tool in ("ruff check", "mypy", "lint-imports"):
        assert tool in lint
    assert all(str(h["entry"]).startswith(".venv/bin/") for h in hooks.values())


@pytest.mark.parametrize("hook", ["ruff", "lint-imports"])
def test_hook_command_runs_clean(hook: str) -> None:
    """The hook's command as pre-commit runs it (ruff given one file), from the repository root."""
    argv = shlex.split(str(_hooks()[hook]["entry"]))
    argv[0] = str(Path(sys.executable).parent / Path(argv[0]).name)
    if hook == "ruff":
        argv.append("diagnostics/ripple.py")
    done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr


def test_changelog_has_an_unreleased_section() -> None:
    text = (ROOT / "CHANGELOG.md").read_text()
    assert "Keep a Changelog" in text and "\n## [Unreleased]\n" in text
