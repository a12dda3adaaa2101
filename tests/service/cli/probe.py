"""Which modules a command of the console script imports: run it in a new interpreter and ask at exit."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Sequence


def loaded_by(args: Sequence[str], watched: Sequence[str]) -> tuple[str, list[str], list[str]]:
    """Run ``iasmon *args`` through the console script's ``main`` in a fresh interpreter.

    Returns its stdout, the ``watched`` packages it imported (a package counts when it or any of its
    submodules is in ``sys.modules`` at exit) and the ``service.cli.*`` modules it imported.
    """
    probe = ("import atexit, json, sys\n"
             f"watched = {tuple(watched)!r}\n"
             "atexit.register(lambda: print(json.dumps([sorted({w for m in sys.modules for w in watched "
             "if m == w or m.startswith(w + '.')}), sorted(m for m in sys.modules "
             "if m.startswith('service.cli.'))]), file=sys.stderr))\n"
             f"sys.argv = ['iasmon', *{[str(a) for a in args]!r}]\n"
             "from service.cli import main\n"
             "main()\n")
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    heavy, cli = json.loads(res.stderr.strip().splitlines()[-1])
    return res.stdout, heavy, cli
