"""The README's command lines run as written, so that the README cannot drift from the code.

- **Every** ``.venv/bin/iasmon`` line of every ``sh`` block (inside ``$(...)`` too) is parsed by the
  CLI itself — its options, their types, choices and required ones — with each command's body
  replaced by a no-op, in a folder holding a placeholder for every file it names.
- The quick blocks **run** in bash in a fresh folder: the simulate/extract/diagnose block (but
  ``baseline simulate``, ``evaluate`` and the loaded baseline, minutes of simulation: parsed only;
  ``bl.json`` is the shipped reference baseline, which is what ``baseline simulate --sensor
  driven-encoder`` builds — the same recipe, ``service/pipeline/reference.py``), and the REST block:
  ``iasmon serve`` on a fresh data directory, the key, the simulated trace and the ``curl`` upload,
  whose answer must be the README's example (``scripts/make_readme_example.py`` writes it).
- Every ``$VARIABLE`` a block uses is defined earlier in the README; the test variables of
  ``.ci/run`` are in it.
- The docker lines need a Docker daemon: skipped here when there is none (saying so);
  ``tests/test_docker.py`` validates the files they use.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shlex
import shutil
import subprocess
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from service.cli import build_app

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
REFERENCE = ROOT / "service" / "data" / "reference-baselines" / "driven-encoder.json"
#: Lines parsed but not run: minutes of simulation each (the reason is printed by the test that runs the rest).
SLOW = ("iasmon baseline simulate", "iasmon evaluate", "make validation", "iasmon identify", "iasmon model calibrate")


def _generator() -> ModuleType:
    spec = importlib.util.spec_from_file_location("make_readme_example", ROOT / "scripts" / "make_readme_example.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


GEN = _generator()


def _lines(block: str) -> list[str]:
    """The block's command lines: continuations joined, and a quote left open runs on to the next line."""
    out: list[str] = []
    pending = ""
    for line in block.replace("\\\n", " ").splitlines():
        if not pending and (not line.strip() or line.lstrip().startswith("#")):
            continue
        pending = f"{pending}\n{line}" if pending else line.strip()
        try:
            shlex.split(pending, comments=True)
        except ValueError:  # an open quote: the command goes on
            continue
        out.append(pending)
        pending = ""
    assert not pending, pending
    return out


def _invocations() -> list[list[str]]:
    """The arguments of every ``.venv/bin/iasmon`` call in the README's sh blocks."""
    calls: list[list[str]] = []
    for block in GEN.sh_blocks(README):
        for line in _lines(block):
            if line.startswith("docker"):
                continue
            tokens = shlex.split(line, comments=True)
            for i, tok in enumerate(tokens):
                if tok.endswith(".venv/bin/iasmon"):
                    args = []
                    for t in tokens[i + 1:]:
                        if t in ("|", "||", "&&", ";"):
                            break
                        if t.endswith(")"):
                            args.append(t[:-1])
                            break
                        args.append(t)
                    calls.append(args)
    return calls


INVOCATIONS = _invocations()


def _no_op(cmd: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    """Replace the body of every command under ``cmd`` by a no-op (the parameters are still parsed).

    Through ``monkeypatch``: the commands are the modules' own click objects, restored after the test.
    """
    if hasattr(cmd, "commands"):
        for sub in cmd.commands.values():
            _no_op(sub, monkeypatch)
    else:
        monkeypatch.setattr(cmd, "callback", lambda **_: None)


def test_the_readme_has_iasmon_lines() -> None:
    assert len(INVOCATIONS) >= 20
    assert {a[0] for a in INVOCATIONS} >= {"simulate", "extract", "diagnose", "baseline", "serve", "keys"}


@pytest.mark.parametrize("args", INVOCATIONS, ids=[" ".join(a)[:60] for a in INVOCATIONS])
def test_every_iasmon_line_parses(args: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    for a in args:
        if re.search(r"\.(wav|json|npy|csv|html)$", a):
            (tmp_path / a).write_text("{}")
    cmd = build_app(args[0])
    _no_op(cmd, monkeypatch)
    cmd.main(args=list(args), prog_name="iasmon", standalone_mode=False)


def test_every_variable_is_defined_before_use() -> None:
    defined: set[str] = set()
    for block in GEN.sh_blocks(README):
        for line in _lines(block):
            code = line.split(" #", 1)[0]
            used = set(re.findall(r"\$\{?([A-Z][A-Z0-9_]*)", code))
            assert used <= defined, (sorted(used - defined), line)
            defined |= set(re.findall(r"(?:^|export |\s)([A-Z][A-Z0-9_]*)=", code))


def test_the_test_variables_of_ci_are_in_the_readme() -> None:
    ci = (ROOT / ".ci" / "run").read_text()
    for name in re.findall(r"export (IASMON_TEST_[A-Z_]+)=", ci):
        assert f"export {name}=" in README, name


def _bash(script: str, cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600, check=False)


def test_the_simulate_extract_diagnose_block_runs(tmp_path: Path) -> None:
    block = next(b for b in GEN.sh_blocks(README) if "iasmon extract crack.wav" in b)
    (tmp_path / ".venv").symlink_to(ROOT / ".venv")
    (tmp_path / "bl.json").write_text(json.dumps(json.loads(REFERENCE.read_text())["baseline"]))
    run = [line for line in _lines(block) if not any(s in line for s in SLOW)]
    assert len(run) >= 6
    env = {**os.environ, "IASMON_DATA_DIR": str(tmp_path / "data")}
    for line in run:
        done = _bash(line, tmp_path, env)
        expect = 1 if "--fail-on fault" in line else 0  # crack.wav's verdict is no fault on the reference bands
        assert done.returncode in (0, expect), (line, done.stderr[-2000:])
    assert (tmp_path / "crack.wav").stat().st_size > 0


def test_the_upload_block_runs_and_answers_the_readme_example(tmp_path: Path) -> None:
    answer = GEN.run_upload(tmp_path)
    assert answer["diagnosis"]["verdict"] == "misfire"
    block = GEN.render(GEN.abridge(answer))
    shown = README.split(GEN.START, 1)[1].split(GEN.END, 1)[0].strip()
    assert shown == block, "the README's example differs: run scripts/make_readme_example.py"


def test_docker_lines_need_a_daemon() -> None:
    docker = shutil.which("docker")
    if docker is None or subprocess.run([docker, "info"], capture_output=True, timeout=30).returncode != 0:
        pytest.skip("no Docker daemon here: the README's docker lines are not run (tests/test_docker.py validates "
                    "compose.yaml, the Dockerfile and the Caddyfile they use)")
    compose = subprocess.run([docker, "compose", "version"], capture_output=True, timeout=30)
    fallback = shutil.which("docker-compose")
    assert compose.returncode == 0 or fallback is not None, "neither docker compose nor docker-compose"
    assert "docker-compose" in README  # the fallback is named
