"""``iasmon simulate`` with the machine of issue 12: mean load, crack model and imperfections as flags.

The JSON and the NPZ say which options were on; a bad value is a clear error with exit status 2.
"""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from service.cli import app
from simulator.response import Response

runner = CliRunner()


def run_json(args):
    res = runner.invoke(app, [*args, "--json", "--quiet"])
    assert res.exit_code == 0, res.stderr
    return json.loads(res.stdout)


def test_default_run_has_no_machine_keys():
    data = run_json(["simulate", "--speed-hz", "20", "--duration-s", "1", "--warmup-s", "0.5"])
    assert "machine" not in data and "imperfections" not in data


def test_flags_reach_the_simulation_and_are_reported(tmp_path):
    out = tmp_path / "r.npz"
    data = run_json(["simulate", "--speed-hz", "20", "--duration-s", "1", "--warmup-s", "0.5",
                     "--condition", "crack", "--crack-stiffness-ratio", "0.5", "--crack-model", "rotation",
                     "--mean-load-nm", "60", "--backlash-um", "103", "--gear-te-um", "15", "--hunting", "0.003",
                     "--encoder-eccentricity-um", "10", "--out", str(out)])
    m = data["machine"]
    assert m["mean_load"] == "propeller" and m["mean_load_nm"] == pytest.approx(60.0)
    assert m["crack_model"] == "rotation" and m["crack_breathing"] == "switching"
    assert set(data["imperfections"]["on"]) == {"backlash", "gear-te", "hunting", "encoder-eccentricity"}
    assert data["imperfections"]["values"]["gear_te_um"] == 15.0
    assert 0.0 <= m["contact_loss_fraction"] <= 1.0
    r = Response.load(out)
    assert r.condition["imperfections"]["backlash_um"] == 103.0 and r.condition["crack_model"] == "rotation"
    assert r.mesh_state is not None and set(np.unique(r.mesh_state)) <= {-1, 0, 1}
    assert r.metadata["machine"]["imperfections"] == m["imperfections"]


def test_imperfections_file_with_flag_override(tmp_path):
    f = tmp_path / "imp.json"
    f.write_text(json.dumps({"coupling_modulation": 0.01, "cylinder_imbalance": 0.08}))
    data = run_json(["simulate", "--speed-hz", "24", "--duration-s", "1", "--warmup-s", "0.5",
                     "--imperfections", str(f), "--cylinder-imbalance", "0.04"])
    assert data["imperfections"]["values"]["coupling_modulation"] == 0.01
    assert data["imperfections"]["values"]["cylinder_imbalance"] == 0.04


@pytest.mark.parametrize("args, message", [
    (["--crack-model", "bending"], "crack model"),
    (["--backlash-um", "-5"], "backlash_um"),
    (["--hunting", "0.2"], "hunting"),
    (["--mean-load", "diesel"], "mean load"),
])
def test_bad_values_exit_2_with_a_clear_message(args, message):
    res = runner.invoke(app, ["simulate", "--speed-hz", "20", "--duration-s", "0.5", "--quiet", *args])
    assert res.exit_code == 2
    assert message in res.stderr


def test_bad_imperfections_file_exits_2(tmp_path):
    f = tmp_path / "imp.json"
    f.write_text(json.dumps({"eccentricity": 3}))
    res = runner.invoke(app, ["simulate", "--speed-hz", "20", "--duration-s", "0.5", "--quiet",
                              "--imperfections", str(f)])
    assert res.exit_code == 2 and "unknown imperfections" in res.stderr
