"""The command line's entry points: the ``iasmon`` console script's target and ``python -m service.cli``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest


def test_python_m_service_cli_runs_a_command() -> None:
    done = subprocess.run([sys.executable, "-m", "service.cli", "crack-stiffness", "--help"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "crack-stiffness" in done.stdout and "--depth-mm" in done.stdout


def test_python_m_service_cli_bad_option_is_usage_error() -> None:
    done = subprocess.run([sys.executable, "-m", "service.cli", "diagnose", "--no-such-option"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2


def _threads_and_blas_vars(args: list[str], env: dict[str, str]) -> tuple[int, dict[str, str | None]]:
    """Run the console script's ``main`` on ``args``: its threads at exit and the BLAS variables it saw."""
    probe = ("import atexit, json, os, sys\n"
             "atexit.register(lambda: print(json.dumps([len(os.listdir('/proc/self/task')), "
             "{v: os.environ.get(v) for v in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')}]), "
             "file=sys.stderr))\n"
             f"sys.argv = ['iasmon', *{args!r}]\n"
             "from service.cli import main\n"
             "main()\n")
    clean = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
                                                               "MKL_NUM_THREADS")}
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300,
                          env={**clean, **env})
    assert done.returncode == 0, done.stderr
    threads, seen = json.loads(done.stderr.strip().splitlines()[-1])
    return threads, seen


_SIMULATE = ["simulate", "--speed-hz", "20", "--duration-s", "0.5", "--warmup-s", "0.5", "--quiet", "--json"]


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts threads through /proc")
def test_a_single_trace_command_runs_without_a_blas_thread_pool(tmp_path: Path) -> None:
    """``iasmon extract`` ends with the one thread it started with (OpenBLAS starts one per core)."""
    from click.testing import CliRunner

    from service.cli import app

    trace = tmp_path / "t.wav"
    made = CliRunner().invoke(app, [*_SIMULATE[:-1], "--trace-out", str(trace)])
    assert made.exit_code == 0, made.output
    threads, seen = _threads_and_blas_vars(["extract", str(trace), "--json"], {})
    assert seen == {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    assert threads == 1
    _, seen = _threads_and_blas_vars(_SIMULATE, {})
    assert seen == {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def test_the_users_blas_setting_is_kept() -> None:
    _, seen = _threads_and_blas_vars(_SIMULATE, {"OMP_NUM_THREADS": "2"})
    assert seen == {"OPENBLAS_NUM_THREADS": None, "OMP_NUM_THREADS": "2", "MKL_NUM_THREADS": None}


@pytest.mark.parametrize("command", ["worker", "serve", "evaluate", "baseline"])
def test_the_service_and_batch_commands_keep_the_default_blas_threads(command: str) -> None:
    _, seen = _threads_and_blas_vars([command, "--help"], {})
    assert seen == {"OPENBLAS_NUM_THREADS": None, "OMP_NUM_THREADS": None, "MKL_NUM_THREADS": None}


def test_the_collector_runs_during_the_command_and_skips_the_imports() -> None:
    """``main`` holds the cyclic collector off only while the command's modules import, then freezes them.

    During the command the collector is on and the objects of the imports (numpy's, click's, the
    command module's) are in the permanent generation, out of every collection.
    """
    probe = ("import gc, json, sys\n"
             "import click\n"
             "seen = []\n"
             "orig = click.Group.main\n"
             "def main(self, *a, **k):\n"
             "    seen.append([gc.isenabled(), gc.get_freeze_count(), 'numpy' in sys.modules])\n"
             "    return orig(self, *a, **k)\n"
             "click.Group.main = main\n"
             "import atexit\n"
             "atexit.register(lambda: print(json.dumps(seen), file=sys.stderr))\n"
             "sys.argv = ['iasmon', 'diagnose', '--help']\n"
             "from service.cli import main as cli_main\n"
             "cli_main()\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    [[enabled, frozen, numpy_loaded]] = json.loads(done.stderr.strip().splitlines()[-1])
    assert enabled and numpy_loaded
    assert frozen > 10_000  # numpy's and the command module's objects, at least
