"""The calibration view a page and a report show, against hand-written summaries (closed-form figures)."""

from __future__ import annotations

import math
import re

from service.pipeline.figures import calibration_svg, calibration_view


def _row(hz: float, feature: str, measured: float, model: float) -> dict[str, object]:
    return {"sensor": "flywheel-pickup", "crank_hz": hz, "feature": feature, "unit": "deg/s", "measured": measured,
            "model": model, "relative_error": model / measured - 1.0}


def test_sigma_residuals_and_provenance_from_the_parameter_file() -> None:
    summary = {"values": {"pressure.scale": 2.0}, "start": {"pressure.scale": 2.5},
               "sigma_log": {"pressure.scale": 0.1}, "determined_by": {"pressure.scale": "recordings"},
               "parameters": {"pressure": {"scale": {"value": 2.0, "unit": "1", "source": "fitted to recordings: x"}}},
               "residuals": [_row(20.0, "0.5x", 10.0, 10.3), _row(20.0, "1.5x", 4.0, 3.9),
                             _row(40.0, "0.5x", 8.0, 8.0)],
               "rms_log_residual": 0.02}
    view = calibration_view(summary)
    assert view is not None
    (p,) = view["parameters"]
    assert math.isclose(p["sigma_pct"], math.expm1(0.1) * 100.0, rel_tol=1e-12)
    assert p["provenance"] == "fitted to recordings: x"
    at20 = next(s for s in view["speeds"] if s["crank_hz"] == 20.0)
    assert math.isclose(at20["rms_pct"], 100.0 * math.sqrt(((0.3 / 10.0) ** 2 + (0.1 / 4.0) ** 2) / 2.0), rel_tol=1e-9)
    assert math.isclose(at20["worst_pct"], 3.0, rel_tol=1e-9)
    assert len(re.findall(r"<title>", view["svg"])) == 3
    assert view["detectable"] == []


def test_no_calibration_and_no_amplitudes() -> None:
    assert calibration_view(None) is None
    assert calibration_view({"values": "x"}) is None
    assert calibration_svg([{"unit": "deg", "measured": 1.0, "model": 2.0, "crank_hz": 20.0, "feature": "p"}]) == ""
