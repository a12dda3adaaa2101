"""``iasmon baseline from-recordings`` and ``iasmon diagnose`` end to end on synthetic traces.

Traces come from a known shaft angle (a driven-shaft-like multi-tone IAS,
tests/diagnostics/_signals.py) through :func:`simulator.encoder.synthesize_trace`.
Eight normal variants spread the overall amplitude (±4 %) and the speed
(25 ± 0.3 Hz); a
"misfire" takes the 0.5x order to 0.73 of normal (the paper's Table 7 ratio);
a "crack" raises 5fd sevenfold (Table 6: 1.85 → 13 °/s) and adds bursts at the
waveform's extrema. Truth: the verdict each was built to show.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from service.cli import app
from simulator.encoder import synthesize_trace, write_trace
from tests.diagnostics import _signals as S

runner = CliRunner()
FS = 102400.0
RATIO = 47.0 / 22.0


def _trace(path: Path, crank_hz: float, *, scale: float = 1.0, half_order: float = 1.0,
           fd5: float = 1.0, burst: float = 0.0, seed: int = 0,
           tones: tuple[tuple[float, float, float], ...] = ()) -> Path:
    fa = 10_000.0
    n = round(12.0 * fa)
    u = crank_hz * np.arange(n) / fa
    fl = np.zeros(n)
    for k, a, ph in (*S.SMOOTH, *tones):
        a = a * (half_order if k == 0.5 else fd5 if k == 5 * S.GEAR else 1.0)
        fl += a * np.cos(2 * np.pi * k * u + ph)
    if burst:
        for e in S.extrema(u[-1]):
            lo, hi = np.searchsorted(u, [e - 0.6, e + 0.6])
            v = u[lo:hi] - e
            fl[lo:hi] += burst * np.cos(np.pi * v / 1.2) ** 2 * np.sin(2 * np.pi * 8.2 * v)
    shaft = 360.0 * crank_hz / RATIO + scale * fl
    angle = np.deg2rad(np.concatenate([[0.0], np.cumsum(0.5 * (shaft[1:] + shaft[:-1]) / fa)]))
    t = np.arange(n) / fa
    volts = synthesize_trace(t, angle, "driven-encoder", sample_rate_hz=FS, noise_v=0.05,
                             seed=seed)
    return write_trace(path, volts, FS)


@pytest.fixture(scope="module")
def baseline_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("normal")
    files = []
    rng = np.random.default_rng(3)
    for i in range(8):
        files.append(_trace(d / f"n{i}.wav", 25.0 + rng.uniform(-0.3, 0.3),
                            scale=rng.uniform(0.96, 1.04), seed=i))
    out = d / "baseline.json"
    res = runner.invoke(app, ["baseline", "from-recordings", *map(str, files), "--sensor",
                              "driven-encoder", "--out", str(out), "--tolerance-hz", "0.5",
                              "--quiet"])
    assert res.exit_code == 0, res.output
    return out


def test_baseline_file(baseline_file: Path) -> None:
    data = json.loads(baseline_file.read_text())
    assert data["format"] == "iasmon-baseline" and data["sensor"] == "driven-encoder"
    assert data["provenance"]["source"] == "recordings"
    assert len(data["provenance"]["parameters"]["files"]) == 8
    (grid,) = data["grid"]
    assert abs(grid["crank_hz"] - 25.0) < 0.3
    assert {"0.5x", "5fd", "ripple_index"} <= set(grid["bands"])
    assert grid["bands"]["0.5x"]["count"] == 8


@pytest.mark.parametrize(("kwargs", "verdict"), [
    ({}, "normal"),
    ({"half_order": 0.73}, "misfire"),
    ({"fd5": 7.0, "burst": 4.0}, "crack"),
    ({"half_order": 0.73, "fd5": 7.0, "burst": 4.0}, "misfire+crack"),
])
def test_diagnose_verdicts(baseline_file: Path, tmp_path: Path, kwargs: dict,
                           verdict: str) -> None:
    trace = _trace(tmp_path / "t.wav", 25.1, seed=11, **kwargs)
    # The paper's rule (5fd and the ripple index) on the paper's crack signature.
    res = runner.invoke(app, ["diagnose", str(trace), "--sensor", "driven-encoder",
                              "--baseline", str(baseline_file), "--rules", "paper", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert {"verdict", "crank_hz", "findings", "components"} <= set(out)
    assert out["verdict"] == verdict, out["findings"]
    assert abs(out["crank_hz"] - 25.1) < 0.01


def test_out_of_range_speed_is_no_baseline(baseline_file: Path, tmp_path: Path) -> None:
    trace = _trace(tmp_path / "t.wav", 27.0, half_order=0.5)
    res = runner.invoke(app, ["diagnose", str(trace), "--baseline", str(baseline_file)])
    assert res.exit_code == 0, res.output
    assert "no-baseline" in res.stdout and "outside" in res.stdout


def test_unknown_rule_set_exits_2(baseline_file: Path, tmp_path: Path) -> None:
    trace = _trace(tmp_path / "t.wav", 25.0)
    res = runner.invoke(app, ["diagnose", str(trace), "--baseline", str(baseline_file), "--rules", "strict"])
    assert res.exit_code == 2 and "neither a rule set" in res.stderr


def test_bad_baseline_exits_2(tmp_path: Path) -> None:
    bad = tmp_path / "b.json"
    bad.write_text('{"format": "iasmon-baseline", "version": 1}')
    trace = _trace(tmp_path / "t.wav", 25.0)
    res = runner.invoke(app, ["diagnose", str(trace), "--baseline", str(bad)])
    assert res.exit_code == 2
    assert res.stderr.startswith("iasmon: error:") and "lacks" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_sensor_mismatch_exits_2(baseline_file: Path, tmp_path: Path) -> None:
    trace = _trace(tmp_path / "t.wav", 25.0)
    res = runner.invoke(app, ["diagnose", str(trace), "--sensor", "flywheel-pickup",
                              "--baseline", str(baseline_file)])
    assert res.exit_code == 2 and "driven-encoder" in res.stderr


def test_too_few_recordings_exits_2(tmp_path: Path) -> None:
    trace = _trace(tmp_path / "t.wav", 25.0)
    res = runner.invoke(app, ["baseline", "from-recordings", str(trace), "--out",
                              str(tmp_path / "b.json"), "--quiet"])
    assert res.exit_code == 2 and "no grid speed has 3" in res.stderr


#: Libraries whose import alone would cost more than the diagnose command's 0.5 s budget
#: (scipy.signal ~0.7 s, numba with a cached kernel ~0.45 s) or that it does not need: the simulator,
#: the service's web and database stack, pydantic (~30 ms, with the settings) and typer (the CLI is
#: click; typer with its pydantic adapters cost ~100 ms of start-up).
HEAVY = ("scipy", "numba", "llvmlite", "simulator", "fastapi", "starlette", "uvicorn", "sqlalchemy", "alembic",
         "matplotlib", "pydantic", "pydantic_core", "pydantic_settings", "typer", "rich", "service.store",
         "service.api", "service.ui", "service.jobs", "service.config")


def test_console_diagnose_imports_no_heavy_library(baseline_file: Path, tmp_path: Path) -> None:
    """The console script runs ``iasmon diagnose`` on numpy alone (issue 5's start-up budget)."""
    from tests.service.cli.probe import loaded_by

    trace = _trace(tmp_path / "t.wav", 25.0)
    out, heavy, _ = loaded_by(["diagnose", trace, "--baseline", baseline_file, "--json"], HEAVY)
    assert json.loads(out)["verdict"] == "normal"
    assert heavy == []


#: Modules the diagnosis of a float WAV recording (the form the simulator writes) does without:
#: ``numpy.ma`` (about 7 ms, which np.median and a bare np.unique import on their first call, to ask
#: whether the input is masked), soundfile (numpy reads that form) and the readers of the other formats.
NOT_FOR_A_WAV = ("numpy.ma", "soundfile", "ctypes.util", "diagnostics.readers._csv", "diagnostics.readers._npy",
                 "diagnostics.readers._mat", "diagnostics.readers._tdms", "diagnostics.readers._hdf5")


@pytest.mark.parametrize(("kwargs", "verdict"), [({}, "normal"), ({"half_order": 0.73}, "misfire"),
                                                 ({"half_order": 0.73, "fd5": 7.0, "burst": 4.0}, "misfire+crack")])
def test_console_diagnose_of_a_wav_loads_neither_numpy_ma_nor_other_readers(
        baseline_file: Path, tmp_path: Path, kwargs: dict, verdict: str) -> None:
    """Each rule's path (the ripple index, the phasors, the sideband and misfire rules) stays off numpy.ma."""
    from tests.service.cli.probe import loaded_by

    trace = _trace(tmp_path / "t.wav", 25.1, seed=11, **kwargs)
    out, loaded, _ = loaded_by(["diagnose", trace, "--baseline", baseline_file, "--rules", "paper", "--json"],
                               NOT_FOR_A_WAV)
    assert json.loads(out)["verdict"] == verdict
    assert loaded == []


@pytest.mark.parametrize(("kwargs", "verdict", "code"), [
    ({}, "normal", 0),
    ({"half_order": 0.73}, "misfire", 1),
    ({"half_order": 0.73, "fd5": 7.0, "burst": 4.0}, "misfire+crack", 1),
])
def test_fail_on_fault_exit_status(baseline_file: Path, tmp_path: Path, kwargs: dict, verdict: str,
                                   code: int) -> None:
    """``--fail-on fault`` exits 1 on a fault verdict (after printing it), 0 otherwise; default 0 always."""
    trace = _trace(tmp_path / "t.wav", 25.1, seed=11, **kwargs)
    args = ["diagnose", str(trace), "--baseline", str(baseline_file), "--rules", "paper", "--json"]
    res = runner.invoke(app, [*args, "--fail-on", "fault"])
    assert res.exit_code == code, res.output
    assert json.loads(res.stdout)["verdict"] == verdict
    assert runner.invoke(app, args).exit_code == 0


def test_fail_on_out_of_range_is_not_a_fault(baseline_file: Path, tmp_path: Path) -> None:
    trace = _trace(tmp_path / "t.wav", 27.0, half_order=0.5)
    res = runner.invoke(app, ["diagnose", str(trace), "--baseline", str(baseline_file), "--fail-on", "fault"])
    assert res.exit_code == 0 and "no-baseline" in res.stdout


def test_fail_on_unknown_choice_exits_2(baseline_file: Path, tmp_path: Path) -> None:
    trace = _trace(tmp_path / "t.wav", 25.0)
    res = runner.invoke(app, ["diagnose", str(trace), "--baseline", str(baseline_file), "--fail-on", "warning"])
    assert res.exit_code == 2


def test_cycle_reference_option(baseline_file: Path, tmp_path: Path) -> None:
    trace = _trace(tmp_path / "t.wav", 25.1, seed=12, half_order=0.73)
    res = runner.invoke(app, ["diagnose", str(trace), "--baseline", str(baseline_file), "--rules", "paper",
                              "--cycle-reference-s", "2.0", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["verdict"] == "misfire" and out["cylinder"] is None
    # a baseline from recordings holds no TDC-referenced phasor; it holds the one referenced to
    # 1.5x, but this trace's 0.5x only shrank (no turn, as no engine's misfire does): not named, and why
    reason = out["cylinder_reason"]
    assert "baseline holds no healthy 0.5x phasor referenced to cylinder 1's TDC" in reason
    assert "straight back" in reason
    res = runner.invoke(app, ["diagnose", str(trace), "--baseline", str(baseline_file), "--json"])
    reason = json.loads(res.stdout)["cylinder_reason"]
    assert "straight back" in reason and "TDC" not in reason
    res = runner.invoke(app, ["diagnose", str(trace), "--baseline", str(baseline_file), "--cycle-reference-s", "99"])
    assert res.exit_code == 2 and "outside" in res.output


#: A 2.5 order for the fit check's third half order (the smooth waveform has none).
TONE_25 = ((2.5, 9.0, -0.7),)


@pytest.fixture(scope="module")
def baseline_25_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("normal25")
    rng = np.random.default_rng(5)
    files = [_trace(d / f"n{i}.wav", 25.0 + rng.uniform(-0.3, 0.3), scale=rng.uniform(0.96, 1.04), seed=20 + i,
                    tones=TONE_25) for i in range(6)]
    out = d / "baseline.json"
    res = runner.invoke(app, ["baseline", "from-recordings", *map(str, files), "--sensor", "driven-encoder",
                              "--out", str(out), "--tolerance-hz", "0.5", "--quiet"])
    assert res.exit_code == 0, res.output
    return out


def test_every_engine_order_halved_is_a_baseline_mismatch_not_a_fault(baseline_25_file: Path,
                                                                      tmp_path: Path) -> None:
    """A machine whose every order is half the baseline's (the trace's whole fluctuation scaled by 0.5):
    the verdict ``baseline-mismatch``, no fault, exit 0 with ``--fail-on fault``; the table and the JSON
    say which orders moved by what factor and how to get a baseline that fits."""
    baseline_file = baseline_25_file
    trace = _trace(tmp_path / "t.wav", 25.1, seed=11, scale=0.5, tones=TONE_25)
    args = ["diagnose", str(trace), "--baseline", str(baseline_file), "--rules", "paper"]
    res = runner.invoke(app, [*args, "--json", "--fail-on", "fault"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["verdict"] == "baseline-mismatch" and {"conditions", "warning_codes"} <= set(out)
    assert abs(out["fit"]["factor"] - 0.5) < 0.03 and out["fit"]["side"] == "below"
    assert out["notes"][0].startswith("baseline-mismatch: this baseline does not describe this machine")
    table = runner.invoke(app, args)
    assert table.exit_code == 0
    assert "verdict      baseline-mismatch" in table.stdout and "Commission a baseline" in table.stdout
    # a misfire (the 0.5x alone down) on the same baseline keeps its fault verdict; the drop is
    # 0.5 of the healthy 0.5x: the tolerance bands of six records (k = 6.5) with the paper rules'
    # margin call a misfire below 0.68 of the mean, so the paper's 0.73 would be normal here
    assert json.loads(runner.invoke(app, ["diagnose", str(_trace(tmp_path / "m.wav", 25.1, seed=11,
                                                                 half_order=0.5, tones=TONE_25)),
                                          "--baseline", str(baseline_file), "--rules", "paper", "--json"]
                                    ).stdout)["verdict"] == "misfire"


def test_report_shows_the_mismatch_and_its_note(baseline_25_file: Path, tmp_path: Path) -> None:
    """``iasmon report`` prints the mismatch's reason and note, and its HTML shows them with the verdict's
    colour class; the page script's verdict list is the library's (served in the page, not copied)."""
    from diagnostics import VERDICTS

    trace = _trace(tmp_path / "t.wav", 25.1, seed=11, scale=0.5, tones=TONE_25)
    out = tmp_path / "r.html"
    res = runner.invoke(app, ["report", str(trace), "--baseline", str(baseline_25_file), "--out", str(out),
                              "--rules", "paper"])
    assert res.exit_code == 0, res.output
    assert "verdict baseline-mismatch" in res.stdout and "Commission a baseline" in res.stdout
    html = out.read_text()
    assert 'class="verdict big v-baseline-mismatch"' in html
    assert '<p class="note" role="note">baseline-mismatch: this baseline does not describe this machine' in html
    start = html.index('<script type="application/json" id="iasmon-verdicts">') + len(
        '<script type="application/json" id="iasmon-verdicts">')
    assert json.loads(html[start:html.index("</script>", start)]) == list(VERDICTS)
