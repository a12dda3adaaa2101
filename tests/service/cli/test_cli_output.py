"""What the command line prints: help at 80 columns, units in every JSON, aligned tables, progress, caveats.

- **Help**: every option name of every command appears whole in its ``--help`` at 80 columns (the
  names are the truth: they come from the commands' own parameters, not from the output).
- **Units**: ``--json`` carries a ``units`` map; degrees per second are spelled one way (``deg/s``),
  never ``°/s``.
- **Tables**: the diagnose table's columns start (left-aligned) or end (right-aligned numbers) at the
  same character on every row.
- **Progress**: a long run draws its bar on stderr when stderr is a terminal (a pseudo-terminal here),
  nothing with ``--quiet`` or when stderr is a pipe.
- **Caveats**: a run-up (a linear ramp of crank speed in closed form, ``tests/diagnostics/drift_signals.py``)
  is diagnosed with its caveat on the verdict line.
"""

from __future__ import annotations

import fcntl
import io
import json
import math
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from service.cli import app
from tests.diagnostics.drift_signals import CRANK_RATIO, MIX, OrderTone, SpeedLaw, order_trace

runner = CliRunner()
ROOT = Path(__file__).parents[3]
REFERENCE = ROOT / "service" / "data" / "reference-baselines" / "driven-encoder.json"
GOLDEN = ROOT / "tests" / "golden"


def _commands() -> list[tuple[list[str], Any]]:
    """Every command of the CLI (click commands) with its path of names."""
    out: list[tuple[list[str], Any]] = []

    def walk(cmd: Any, path: list[str]) -> None:
        if hasattr(cmd, "commands"):
            for name, sub in cmd.commands.items():
                walk(sub, [*path, name])
        else:
            out.append((path, cmd))

    walk(app, [])
    return out


COMMANDS = _commands()


@pytest.mark.parametrize("path,cmd", COMMANDS, ids=[" ".join(p) for p, _ in COMMANDS])
def test_help_at_80_columns_shows_every_option_name_whole(path: list[str], cmd: Any) -> None:
    res = runner.invoke(app, [*path, "--help"], env={"COLUMNS": "80"}, terminal_width=80)
    assert res.exit_code == 0, res.output
    names = [opt for p in cmd.params if p.param_type_name == "option" for opt in p.opts]
    for name in names:
        assert re.search(rf"(^|[\s,/]){re.escape(name)}([\s,/=]|$)", res.output, re.M), (name, res.output)
    assert "…" not in res.output


def test_the_crack_stiffness_ratio_option_is_whole_in_simulate_help() -> None:
    res = runner.invoke(app, ["simulate", "--help"], env={"COLUMNS": "80"}, terminal_width=80)
    assert "--crack-stiffness-ratio" in res.output


@pytest.fixture(scope="module")
def baseline_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ref") / "driven-encoder.json"
    path.write_text(json.dumps(json.loads(REFERENCE.read_text())["baseline"]))
    return path


def test_diagnose_json_has_units_and_one_spelling(baseline_file: Path) -> None:
    res = runner.invoke(app, ["diagnose", str(GOLDEN / "misfire-30hz.wav"), "--baseline", str(baseline_file),
                              "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    units = data["units"]
    assert (units["crank_hz"], units["components"], units["0.5x"]) == ("Hz", "deg/s", "deg/s")
    assert {f["unit"] for f in data["findings"]} <= {"deg/s", "1", "deg"}
    assert "°/s" not in res.stdout and "\\u00b0/s" not in res.stdout


def test_extract_json_has_units(tmp_path: Path) -> None:
    res = runner.invoke(app, ["extract", str(GOLDEN / "normal-25hz.wav"), "--json"])
    assert res.exit_code == 0, res.output
    units = json.loads(res.stdout)["units"]
    assert (units["shaft_hz"], units["timing_noise_s"], units["5fd"], units["signal_max_v"]) == (
        "Hz", "s", "deg/s", "V")


def _columns(line: str) -> list[tuple[int, int]]:
    return [(m.start(), m.end()) for m in re.finditer(r"\S+(?: \S+)*", line)]


def test_diagnose_table_is_aligned(baseline_file: Path) -> None:
    res = runner.invoke(app, ["diagnose", str(GOLDEN / "misfire-30hz.wav"), "--baseline", str(baseline_file)])
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("rule "))
    header = _columns(lines[start])
    names = [lines[start][a:b] for a, b in header]
    assert names == ["rule", "feature", "value", "band min", "band max", "threshold", "direction", "exceeded", "unit"]
    right = {"value", "band min", "band max", "threshold"}
    rows = [line for line in lines[start + 1:] if line.split(" ", 1)[0] in ("misfire", "crack", "imbalance")]
    assert any(r.startswith("imbalance") for r in rows)  # the row the misalignment was seen on
    for row in rows:
        cells = _columns(row)
        assert len(cells) == len(header), row
        for (a, b), (ha, hb), name in zip(cells, header, names, strict=True):
            assert (b == hb) if name in right else (a == ha), (name, row)


def test_diagnose_summary_says_the_cylinder_and_why(baseline_file: Path) -> None:
    res = runner.invoke(app, ["diagnose", str(GOLDEN / "misfire-30hz.wav"), "--baseline", str(baseline_file)])
    out = res.stdout
    # the golden trace is a misfire of cylinder 2 (tests/golden/test_golden.py)
    assert out.splitlines()[0] == "verdict      misfire (cylinder 2)"
    assert "why          Misfire at 30 Hz crank speed" in out
    assert "severity: a misfire of about" in out and "misfire_fraction=" not in out
    assert "condition    crack-not-assessable" in out


def _npy(x: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, x)
    return buf.getvalue()


def test_a_run_up_is_diagnosed_with_its_caveat(baseline_file: Path, tmp_path: Path) -> None:
    cr = CRANK_RATIO["driven-encoder"]
    law = SpeedLaw("ramp", 2 * math.pi * 19.0 / cr, 10.0, w1=2 * math.pi * 37.0 / cr)
    trace = tmp_path / "run-up.npy"
    trace.write_bytes(_npy(order_trace("driven-encoder", law, (*MIX, OrderTone("1.5x", 10.0)), noise_v=0.01,
                                       seed=5)))
    args = ["diagnose", str(trace), "--baseline", str(baseline_file), "--sample-rate-hz", "102400"]
    text = runner.invoke(app, args)
    assert text.exit_code == 0, text.output
    first = text.stdout.splitlines()[0]
    assert first.startswith("verdict") and first.endswith("order-domain verdict with 1 caveat")
    assert "caveat       run-up: the crank speed rose from" in text.stdout
    data = json.loads(runner.invoke(app, [*args, "--json"]).stdout)
    (caveat,) = data["caveats"]
    lo, hi = (float(x) for x in re.search(r"rose from ([\d.]+) to ([\d.]+) Hz", caveat).groups())  # type: ignore[union-attr]
    assert 19.0 <= lo < hi <= 37.0


def _stderr_of(args: list[str], *, tty: bool) -> str:
    """What the command wrote on stderr, with stderr a pseudo-terminal (``tty``) or a pipe."""
    cmd = [sys.executable, "-m", "service.cli", *args]
    env = {**os.environ, "COLUMNS": "100"}
    if not tty:
        return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300, check=True).stderr
    master, slave = pty.openpty()
    # a terminal of 24 x 100 characters (a new pseudo-terminal has size 0 x 0, on which tqdm draws nothing)
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=slave, env=env)
    os.close(slave)
    chunks = []
    while True:
        ready, _, _ = select.select([master], [], [], 1.0)
        if ready:
            try:
                data = os.read(master, 4096)
            except OSError:
                break
            if not data:
                break
            chunks.append(data)
        elif proc.poll() is not None:
            break
    proc.wait(timeout=300)
    os.close(master)
    assert proc.returncode == 0
    return b"".join(chunks).decode("utf-8", "replace")


@pytest.mark.parametrize("quiet", [False, True])
def test_progress_on_a_terminal_and_silent_with_quiet(tmp_path: Path, quiet: bool) -> None:
    args = ["baseline", "simulate", "--speeds-hz", "20,30", "--variants", "2", "--duration-s", "2", "--no-severity",
            "--out", str(tmp_path / "bl.json"), *(["--quiet"] if quiet else [])]
    err = _stderr_of(args, tty=True)
    if quiet:
        assert "%|" not in err
    else:
        assert "baseline" in err and "100%|" in err


def test_no_progress_when_stderr_is_not_a_terminal(tmp_path: Path) -> None:
    args = ["baseline", "simulate", "--speeds-hz", "20,30", "--variants", "2", "--duration-s", "2", "--no-severity",
            "--out", str(tmp_path / "bl.json")]
    assert "%|" not in _stderr_of(args, tty=False)
