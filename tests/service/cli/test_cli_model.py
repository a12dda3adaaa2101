"""The model commands of the CLI: contracts of their JSON and clean failures."""

import json

from click.testing import CliRunner

from service.cli import app

runner = CliRunner()


def test_modal_json_contract():
    res = runner.invoke(app, ["modal", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert set(data) == {"crankshaft", "gearbox", "coupled", "units"}
    assert [len(data[k]) for k in ("crankshaft", "gearbox", "coupled")] == [4, 4, 8]
    assert data["units"] == {"min_hz": "Hz", "max_hz": "Hz"}
    for rows in (data[k] for k in ("crankshaft", "gearbox", "coupled")):
        assert rows[0] == {"mode": 1, "min_hz": 0.0, "max_hz": 0.0}
        assert [r["mode"] for r in rows] == list(range(1, len(rows) + 1))
    assert abs(data["crankshaft"][1]["max_hz"] - 10.2199) < 0.01


def test_modal_table_shows_paper_values():
    res = runner.invoke(app, ["modal"])
    assert res.exit_code == 0
    assert "218.9472" in res.stdout and "paper min" in res.stdout


def test_mesh_stiffness_json():
    res = runner.invoke(app, ["mesh-stiffness", "--json"])
    data = json.loads(res.stdout)
    assert abs(data["contact_ratio"] - 1.6622) < 1e-3
    assert data["km_min_n_per_m"] < data["km_mean_n_per_m"] < data["km_max_n_per_m"]


def test_crack_stiffness_json():
    res = runner.invoke(app, ["crack-stiffness", "--depth-mm", "3", "--json"])
    data = json.loads(res.stdout)
    assert set(data) >= {"flexibility_rad_per_nm", "kd0_nm_per_rad", "open_stiffness_ratio"}
    assert 0.99 < data["open_stiffness_ratio"] < 1.0


def test_bad_input_exit_2_one_line():
    res = runner.invoke(app, ["crack-stiffness", "--depth-mm", "-1"])
    assert res.exit_code == 2
    assert res.stderr.strip().startswith("iasmon: error:") and len(res.stderr.strip().splitlines()) == 1
    res = runner.invoke(app, ["modal", "--parameters", "no-such-set"])
    assert res.exit_code == 2 and "no-such-set" in res.stderr
