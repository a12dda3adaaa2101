"""The README's example upload answer, from a real run of the README's own commands.

Runs what the README's "The REST service" section says, as written: ``iasmon serve`` on a fresh data
directory (a free port instead of 8000), ``KEY=$(iasmon keys create --role writer)``, ``iasmon simulate
... --trace-out run-0412.wav`` and the ``curl`` upload, in a temporary directory; abridges the answer
(:func:`abridge`) and writes it between the README's ``<!-- example-upload:start -->`` and
``<!-- example-upload:end -->`` markers. ``--check`` writes nothing and exits 1 when the README's block
differs from the run (``tests/test_readme_commands.py`` runs the same check).

    .venv/bin/python scripts/make_readme_example.py [--check]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
START, END = "<!-- example-upload:start -->", "<!-- example-upload:end -->"
#: Significant digits the example shows (a run on another machine may differ further down).
DIGITS = 4


def sh_blocks(text: str) -> list[str]:
    """The README's ``sh`` code blocks, in order."""
    return re.findall(r"```sh\n(.*?)```", text, re.S)


def upload_block(text: str) -> str:
    """The block that issues the key, simulates the trace and uploads it."""
    return next(b for b in sh_blocks(text) if "keys create --role writer" in b and "/api/v1/recordings" in b)


def _round(x: Any) -> Any:
    if isinstance(x, float):
        return float(f"{x:.{DIGITS}g}")
    if isinstance(x, dict):
        return {k: _round(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_round(v) for v in x]
    return x


def abridge(answer: dict[str, Any]) -> dict[str, Any]:
    """The part of the upload's answer the README shows, numbers to :data:`DIGITS` significant digits."""
    ext = answer["extraction"]
    diag = answer["diagnosis"]
    detail = diag["detail"]
    comps = ext["components"]
    findings = [{k: f.get(k) for k in ("rule", "feature", "value", "threshold", "direction", "exceeded", "unit",
                                       "severity") if f.get(k) is not None}
                | {"band": {k: f["band"][k] for k in ("min", "max", "count")}} for f in diag["findings"]]
    return _round({
        # the trace's bytes, so its hash, follow the last bit of the simulation's floating point,
        # which differs between machines (the kernels are compiled for the host CPU): the README shows that a
        # hash is answered, not which one
        "id": answer["id"], "sha256": "…", "format": answer["format"],
        "recorded_at": answer["recorded_at"],
        "extraction": {"crank_hz": ext["crank_hz"], "components": {k: comps[k] for k in ("0.5x", "1x", "1fd")},
                       "components_unit": ext["components_unit"]},
        "diagnosis": {"verdict": diag["verdict"], "baseline_id": diag["baseline_id"], "crank_hz": diag["crank_hz"],
                      "findings": findings, "caveats": diag["caveats"], "explanation": diag["explanation"][:2],
                      "detail": {"cylinder": detail.get("cylinder"), "notes": detail.get("notes"),
                                 "warning_codes": detail.get("warning_codes")}},
    })


def render(example: dict[str, Any]) -> str:
    """The README's block: the abridged answer as JSON, one finding and one sentence a line."""
    def j(x: Any) -> str:
        return json.dumps(x, ensure_ascii=False)

    d = example["diagnosis"]
    head = {k: example[k] for k in ("id", "sha256", "format", "recorded_at")}
    lines = [j(head)[:-1] + ",", f' "extraction": {j(example["extraction"])},',
             ' "diagnosis": ' + j({k: d[k] for k in ("verdict", "baseline_id", "crank_hz")})[:-1] + ",",
             '   "findings": [']
    lines += [f"     {j(f)}," for f in d["findings"]]
    lines[-1] = lines[-1][:-1] + "],"
    lines.append(f'   "caveats": {j(d["caveats"])},')
    lines.append('   "explanation": [')
    lines += [f"     {j(x)}," for x in d["explanation"]]
    lines[-1] = lines[-1][:-1] + ", …],"
    lines.append(f'   "detail": {j(d["detail"])[:-1]}, …}}}}}}')
    return "```json\n" + "\n".join(lines) + "\n```"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run_upload(workdir: Path) -> dict[str, Any]:
    """Run the README's serve and upload commands as written in ``workdir``; the upload's JSON answer."""
    text = README.read_text(encoding="utf-8")
    port = _free_port()
    (workdir / ".venv").symlink_to(ROOT / ".venv")
    env = {**os.environ, "IASMON_DATA_DIR": str(workdir / "data"), "IASMON_PORT": str(port)}
    for k in ("IASMON_DATABASE_URL", "IASMON_TRACE_DIR", "IASMON_QUEUE_URL"):
        env.pop(k, None)
    serve = subprocess.Popen([str(ROOT / ".venv" / "bin" / "iasmon"), "serve"], cwd=workdir, env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=1):
                    break
            except OSError:
                if serve.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError("iasmon serve did not start") from None
                time.sleep(0.2)
        script = upload_block(text).replace("127.0.0.1:8000", f"127.0.0.1:{port}")
        done = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=workdir, env=env, capture_output=True,
                              text=True, timeout=600, check=False)
        if done.returncode != 0:
            raise RuntimeError(f"the README's upload block failed ({done.returncode}): {done.stderr[-2000:]}")
        # the simulate command's own summary comes first; curl's answer is the last line
        return dict(json.loads([line for line in done.stdout.splitlines() if line.strip()][-1]))
    finally:
        serve.terminate()
        serve.wait(30)


def replace_block(text: str, block: str) -> str:
    """``text`` with the example between the markers replaced by ``block``."""
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{START}\n{block}\n{END}{tail}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 when the README differs")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        block = render(abridge(run_upload(Path(tmp))))
    text = README.read_text(encoding="utf-8")
    new = replace_block(text, block)
    if args.check:
        if new != text:
            print("README.md's example upload differs from a run of its commands:\n" + block, file=sys.stderr)
            return 1
        return 0
    README.write_text(new, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
