"""Parameters: units, provenance and the JSON round trip."""

import json

import pytest

from simulator.errors import ParameterError
from simulator.parameters import DrivetrainParameters


class TestProvenance:
    def test_every_parameter_has_unit_and_source(self):
        data = DrivetrainParameters().to_dict()
        for group in DrivetrainParameters.GROUPS:
            for name, entry in data[group].items():
                assert entry["unit"], f"{group}.{name} has no unit"
                assert entry["source"], f"{group}.{name} has no source"

    def test_table_values_in_si(self):
        p = DrivetrainParameters()
        assert p.crankshaft.I0 == pytest.approx(1.81e5 * 1e-6)  # kg mm^2 -> kg m^2
        assert p.crankshaft.K1 == pytest.approx(2.055e7 * 1e-3)  # N mm/rad -> N m/rad
        assert p.source("crankshaft.K1").startswith("paper Table 1")
        assert p.source("gearbox.Ip").startswith("identified")

    def test_changed_value_carries_its_own_source(self):
        p = DrivetrainParameters().with_values({"gearbox.Kc": 700.0}, "assumed: test")
        assert p.gearbox.Kc == 700.0
        assert p.source("gearbox.Kc") == "assumed: test"
        assert DrivetrainParameters().gearbox.Kc != 700.0


class TestJson:
    def test_round_trip(self, tmp_path):
        p = DrivetrainParameters().with_values({"load.amplitudes": (1.0, 2.0, 3.0)}, "assumed: x")
        path = tmp_path / "p.json"
        p.save(path)
        q = DrivetrainParameters.from_file(path)
        assert q.to_dict() == p.to_dict()
        assert q.load.amplitudes == (1.0, 2.0, 3.0)

    def test_partial_file_with_bare_numbers(self, tmp_path):
        path = tmp_path / "p.json"
        path.write_text(json.dumps({"name": "other", "crankshaft": {"I3": 0.5}}))
        q = DrivetrainParameters.from_file(path)
        assert q.name == "other"
        assert q.crankshaft.I3 == 0.5
        assert q.crankshaft.I0 == DrivetrainParameters().crankshaft.I0

    @pytest.mark.parametrize(
        ("content", "message"),
        [
            ("{not json", "not valid JSON"),
            ('{"engine": {}}', "unknown parameter groups"),
            ('{"crankshaft": {"I9": 1}}', "unknown parameter"),
            ('{"crankshaft": {"I0": -1}}', "must be positive"),
            ('{"crankshaft": {"I0": "heavy"}}', "invalid value"),
            ('{"gearbox": {"teeth_pinion": 22.5}}', "invalid value"),
            ('{"pressure": {"shape": "square"}}', "pressure.shape"),
            ("[1, 2]", "JSON object"),
        ],
    )
    def test_bad_files_are_clear_errors(self, tmp_path, content, message):
        path = tmp_path / "p.json"
        path.write_text(content)
        with pytest.raises(ParameterError, match=message):
            DrivetrainParameters.from_file(path)
