"""Every ``--help`` of the command line says what it said before its start-up was made cheaper.

``golden/help.json`` holds the help page of every command and group as click prints them (its test
runner, 80 columns): names, options, defaults and help texts are a contract; the root page is the one
the full CLI prints, though ``iasmon --help`` lists ``service.cli.SUMMARIES`` without importing a
command. ``IASMON_REGENERATE_GOLDEN=1`` rewrites it from the code, for a change of the help that is
meant (the move from typer to click changed only the format: metavars, the usage line).

The start-up guards: ``iasmon --help`` imports no command module and no library beyond the CLI's
own (click: neither typer nor pydantic); each command's ``--help`` imports its own module and none
of the heavy libraries.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from click.testing import CliRunner

from service.cli import COMMANDS, SUMMARIES, app, build_app
from tests.service.cli.probe import loaded_by

GOLDEN = Path(__file__).with_name("golden") / "help.json"
runner = CliRunner()


def _pages() -> dict[str, str]:
    """The help page of every command and group of the full CLI, keyed by the command path."""
    pages: dict[str, str] = {}

    def walk(cmd: object, path: list[str]) -> None:
        res = runner.invoke(app, [*path, "--help"])
        assert res.exit_code == 0, (path, res.output)
        pages[" ".join(path)] = res.stdout
        for name, sub in getattr(cmd, "commands", {}).items():
            walk(sub, [*path, name])

    walk(app, [])
    return pages


def test_every_help_page_is_unchanged() -> None:
    pages = _pages()
    if os.environ.get("IASMON_REGENERATE_GOLDEN"):
        GOLDEN.write_text(json.dumps(pages, indent=1, sort_keys=True) + "\n")
    expected = json.loads(GOLDEN.read_text())
    assert sorted(pages) == sorted(expected)
    for path, text in expected.items():
        assert pages[path] == text, f"iasmon {path} --help changed"


def test_the_index_lists_what_the_commands_say() -> None:
    """The root help written from SUMMARIES (no command imported) is the full CLI's, at any width."""
    assert set(SUMMARIES) == set(COMMANDS)
    indexed = build_app(None, index=True)
    for width in (60, 80, 100, 140):
        mine = runner.invoke(indexed, ["--help"], terminal_width=width)
        full = runner.invoke(app, ["--help"], terminal_width=width)
        assert mine.exit_code == full.exit_code == 0
        assert mine.stdout == full.stdout
    assert runner.invoke(indexed, ["--help"]).stdout == json.loads(GOLDEN.read_text())[""]


@pytest.mark.parametrize("args", [[], ["no-such-command"], ["--no-such-option"]])
def test_the_index_fails_as_the_full_cli(args: list[str]) -> None:
    mine = runner.invoke(build_app(None, index=True), args)
    full = runner.invoke(app, args)
    assert mine.exit_code == full.exit_code == 2
    assert (mine.stdout, mine.stderr) == (full.stdout, full.stderr)


#: Libraries a help page never needs: scipy, numba, the web and database stack, typer (the CLI is click).
HEAVY = ("scipy", "numba", "llvmlite", "fastapi", "starlette", "sqlalchemy", "matplotlib", "uvicorn",
         "service.api", "service.ui", "service.store", "typer")
#: What the root help does not import either: it lists the commands from SUMMARIES with click alone.
ROOT_HELP_FREE = ("numpy", "pydantic", "simulator", "diagnostics", "rich", "tqdm")


def _loaded(args: list[str]) -> tuple[list[str], list[str]]:
    """Run the console script's ``main`` on ``args``; the heavy libraries and CLI modules it imported."""
    _, heavy, cli = loaded_by(args, (*HEAVY, *ROOT_HELP_FREE))
    return heavy, cli


def test_root_help_imports_no_command() -> None:
    heavy, cli = _loaded(["--help"])
    assert heavy == [] and cli == ["service.cli._params"]  # the click classes, no command module


@pytest.mark.parametrize("path", sorted(json.loads(GOLDEN.read_text()).keys() - {""}))
def test_command_help_imports_its_module_and_no_heavy_library(path: str) -> None:
    heavy, _ = _loaded([*path.split(), "--help"])
    assert [h for h in heavy if h not in ROOT_HELP_FREE] == []
