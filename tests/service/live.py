"""The real service in a subprocess (``python -m service.cli serve``) on a fresh data directory.

For tests that need what only a running server shows: its start-up output, the
shipped baselines installed on first start, pages in a real browser.
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

__all__ = ["LiveServer", "free_port"]

ROOT = Path(__file__).resolve().parents[2]
_KEY = re.compile(r"created an admin key \(shown only this once\):\s*\n\s*(\S+)")


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class LiveServer:
    """``iasmon serve`` with ``IASMON_DATA_DIR=data_dir`` (nothing else set), stopped by :meth:`stop`.

    Attributes
    ----------
    url : str
        ``http://127.0.0.1:<port>``.
    health_at : float
        ``time.monotonic()`` when ``/health`` first answered 200.
    admin_key : str
        The admin key the first start printed.
    """

    def __init__(self, data_dir: Path, *, timeout_s: float = 120.0, extra_env: dict[str, str] | None = None,
                 args: tuple[str, ...] = ()):
        self.data_dir = data_dir
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = {k: v for k, v in os.environ.items() if not k.startswith("IASMON_")}
        env.update({"IASMON_DATA_DIR": str(data_dir), "PYTHONPATH": str(ROOT), **(extra_env or {})})
        data_dir.mkdir(parents=True, exist_ok=True)
        self.stdout_path = data_dir.parent / f"{data_dir.name}-stdout.log"
        self.stderr_path = data_dir.parent / f"{data_dir.name}-stderr.log"
        self._out = self.stdout_path.open("w")
        self._err = self.stderr_path.open("w")
        self.proc = subprocess.Popen([sys.executable, "-m", "service.cli", "serve", "--port", str(self.port), *args],
                                     cwd=data_dir.parent, env=env, stdout=self._out, stderr=self._err)
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                if httpx.get(f"{self.url}/health", timeout=2).status_code == 200:
                    self.health_at = time.monotonic()
                    break
            except httpx.HTTPError:
                pass
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"the service did not start:\n{self.stderr()}")
            time.sleep(0.05)
        match = _KEY.search(self.stdout())
        if match is None:
            self.stop()
            raise RuntimeError(f"no admin key printed:\n{self.stdout()}")
        self.admin_key = match.group(1)

    def stdout(self) -> str:
        """What the server printed on stdout so far."""
        self._out.flush()
        return self.stdout_path.read_text()

    def stderr(self) -> str:
        """What the server printed on stderr so far (its log)."""
        self._err.flush()
        return self.stderr_path.read_text()

    def stop(self) -> None:
        """Stop the server (SIGTERM, then SIGKILL after 20 s)."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self._out.close()
        self._err.close()
