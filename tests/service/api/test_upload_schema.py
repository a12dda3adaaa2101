"""The upload's documented form is generated from the form model, and its formats are the reader library's.

Truth: the reader library's own list of formats (``diagnostics.TRACE_FORMATS``), the form
model's fields, and what the form model accepts and refuses at the documented bounds.
"""

from __future__ import annotations

from typing import Any, get_args

import pytest
from pydantic import ValidationError

from diagnostics import TRACE_FORMATS
from service.api.routes.recordings import _UPLOAD_SCHEMA
from service.schemas import RecordingForm, TraceFormat


def test_the_formats_are_the_readers() -> None:
    assert get_args(TraceFormat) == tuple(TRACE_FORMATS)
    assert _UPLOAD_SCHEMA["properties"]["format"]["enum"] == list(TRACE_FORMATS)


def test_every_form_field_and_the_file_documented() -> None:
    assert set(_UPLOAD_SCHEMA["properties"]) == set(RecordingForm.model_fields) | {"file"}
    assert _UPLOAD_SCHEMA["required"] == ["file", "asset", "sensor"]
    assert _UPLOAD_SCHEMA["properties"]["file"]["format"] == "binary"
    assert all("anyOf" not in p and "default" not in p for p in _UPLOAD_SCHEMA["properties"].values())


@pytest.mark.parametrize("field", ["sample_rate_hz", "cycle_reference_s"])
def test_documented_bounds_are_the_models(field: str) -> None:
    prop: dict[str, Any] = _UPLOAD_SCHEMA["properties"][field]
    base = {"asset": "a", "sensor": "s"}
    RecordingForm.model_validate({**base, field: prop["minimum"]})
    RecordingForm.model_validate({**base, field: prop["maximum"]})
    with pytest.raises(ValidationError):
        RecordingForm.model_validate({**base, field: prop["maximum"] * 1.001 + 1})
    with pytest.raises(ValidationError):
        RecordingForm.model_validate({**base, field: prop["minimum"] - 1})


def test_the_sensor_presets_are_the_extraction_librarys() -> None:
    from diagnostics.sensors import SENSOR_PRESETS
    from service.pipeline.reference import REFERENCE_SENSORS
    from service.schemas import SensorPreset

    assert set(get_args(SensorPreset)) == set(SENSOR_PRESETS)
    assert REFERENCE_SENSORS == get_args(SensorPreset)
