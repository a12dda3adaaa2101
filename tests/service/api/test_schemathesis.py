"""Property-based run over the whole OpenAPI schema (bounded): no 5xx, responses conform.

Runs on its own app and fresh database per backend (random DELETEs must not revoke the
keys other tests use), seeded with a recording, a diagnosis and a baseline so that GETs
by id also hit real rows; the job runner is stopped, so accepted jobs stay queued.
Any 5xx fails.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import io
import itertools
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.checks import CHECKS, load_all_checks
from sqlalchemy import select

from service.app import create_app
from service.store.baselines import store_baseline
from service.store.keys import create_key
from service.store.models import Diagnosis, Recording, Sensor, utcnow
from tests.service.api.test_upload import tone_pulses
from tests.service.conftest import fresh_database, make_settings

MAX_EXAMPLES = 8
MODES = (GenerationMode.POSITIVE, GenerationMode.NEGATIVE)


@pytest.fixture(scope="module")
def fuzz_service(backend: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    tmp: Path = tmp_path_factory.mktemp(f"fuzz-{backend}")
    db = fresh_database(backend, tmp)
    # Jobs are accepted (202, rows) but not run (no worker): a generated simulation request
    # could otherwise keep a worker busy for minutes on a shared machine.
    app = create_app(make_settings(db.url, tmp / "traces", workers=1, embedded_worker=False))
    try:
        with TestClient(app):
            with app.state.sessions.begin() as s:
                key = create_key(session=s, role="admin").secret
                sensor = s.scalars(select(Sensor).where(Sensor.name == "driven-encoder")).one()
                b = store_baseline(session=s, sensor=sensor, source="simulation", data={"bands": []}, provenance={})
                for i in range(3):
                    # a real trace in the store, so that the IAS and spectrum of each row can be read
                    buf = io.BytesIO()
                    np.savez(buf, voltage=tone_pulses(20.0 + i, 100.0, 102400.0, 1.0, seed=i), fs=102400.0)
                    data = buf.getvalue()
                    sha = hashlib.sha256(data).hexdigest()
                    path = app.state.store.path_for(sha)
                    path.parent.mkdir(parents=True, exist_ok=True)
                    path.write_bytes(data)
                    rec = Recording(
                        asset_id=sensor.asset_id,
                        sensor_id=sensor.id,
                        sha256=sha,
                        size_bytes=len(data),
                        format="npz",
                        sample_rate_hz=102400.0,
                        recorded_at=utcnow(),
                        extraction={"shaft_hz": 10.0},
                    )
                    s.add(rec)
                    s.flush()
                    s.add(
                        Diagnosis(
                            recording_id=rec.id,
                            asset_id=sensor.asset_id,
                            sensor_id=sensor.id,
                            baseline_id=b.id,
                            verdict="normal",
                            crank_hz=21.4,
                            findings=[],
                            detail={},
                            recorded_at=rec.recorded_at,
                        )
                    )
            yield {"app": app, "headers": {"X-API-Key": key}}
    finally:
        db.drop()


load_all_checks()
#: Every check schemathesis has (conformance of status, headers, content type, body and the
#: ``Allow`` header; valid data accepted and invalid refused; auth; no 5xx; the stateful ones).
ALL_CHECKS = list(CHECKS.get_all())


def _in_the_future(case: Any) -> bool:
    """Whether a case's ``recorded_at`` lies beyond the server's clock: the one rule of the upload
    that a schema cannot state (it moves with the clock; its own test is
    ``test_attacks.TestUploadIntegrity.test_far_future_recorded_at_422``)."""
    body = case.body if isinstance(case.body, dict) else {}
    value = body.get("recorded_at", (case.query or {}).get("recorded_at"))  # a raw upload's is in the query
    if not isinstance(value, str):
        return False
    try:
        at = dt.datetime.fromisoformat(value)
    except ValueError:
        return False
    return at.tzinfo is not None and at > dt.datetime.now(dt.UTC)


def _nul_in(value: Any) -> bool:
    """Whether a NUL character lies anywhere in free-form JSON (keys or strings, at any depth)."""
    if isinstance(value, str):
        return "\x00" in value
    if isinstance(value, dict):
        return any(_nul_in(k) or _nul_in(v) for k, v in value.items())
    if isinstance(value, list):
        return any(_nul_in(v) for v in value)
    return False


def _nul_in_free_json(case: Any) -> bool:
    """Whether a case's free-form JSON (an asset's ``params``) holds a NUL: refused (422) because
    PostgreSQL's jsonb cannot store one, a rule a JSON schema of an open object cannot state (its own
    test is ``test_attacks``' NUL cases)."""
    body = case.body if isinstance(case.body, dict) else {}
    return _nul_in(body.get("params"))


def _duplicate_sensor_names(case: Any) -> bool:
    """Whether a new asset names two of its sensors alike: refused (422), a uniqueness of one
    property across array items that a JSON schema cannot state (its own test is
    ``test_assets.TestAssets.test_bad_input_422_and_nothing_stored``)."""
    body = case.body if isinstance(case.body, dict) else {}
    sensors = body.get("sensors")
    if not isinstance(sensors, list):
        return False
    names = [s.get("name") for s in sensors if isinstance(s, dict)]
    return len(set(names)) != len(names)


def _upload_fields_misplaced(case: Any) -> bool:
    """Whether an upload sends query parameters with a multipart body, or a raw body
    (``application/octet-stream``) without ``asset`` and ``sensor`` in the query: refused (422), since a
    multipart upload's text fields go in its body and a raw upload's in the query, a tie between
    parameters and one media type that OpenAPI cannot state (its own test is ``test_upload_digest``)."""
    media_type = case.media_type or ""
    query = case.query or {}
    if media_type.startswith("multipart/"):
        return bool(query)
    return media_type == "application/octet-stream" and not {"asset", "sensor"} <= set(query)


def _schema_cannot_state(case: Any) -> bool:
    """The schema-valid cases the service refuses by a rule the schema cannot state."""
    return (_in_the_future(case) or _nul_in_free_json(case) or _duplicate_sensor_names(case)
            or _upload_fields_misplaced(case))


def test_no_server_error_and_conforming(fuzz_service: dict[str, Any]) -> None:
    """Every operation, ``MAX_EXAMPLES`` generated cases each (deterministic)."""
    schema = schemathesis.openapi.from_asgi("/openapi.json", fuzz_service["app"])
    failures: dict[str, str] = {}
    n_ops = 0
    for result, mode in itertools.product(list(schema.get_all_operations()), MODES):
        operation = result.ok()
        n_ops += mode is GenerationMode.POSITIVE

        strategy = operation.as_strategy(generation_mode=mode)
        if mode is GenerationMode.POSITIVE:
            strategy = strategy.filter(lambda case: not _schema_cannot_state(case))

        @given(case=strategy)
        @settings(
            max_examples=MAX_EXAMPLES,
            deadline=None,
            derandomize=True,
            database=None,
            suppress_health_check=list(HealthCheck),
        )
        def run(case: Any) -> None:
            response = case.call(headers=dict(fuzz_service["headers"]))
            case.validate_response(response, checks=ALL_CHECKS, headers=dict(fuzz_service["headers"]))

        try:
            run()
        except Unsatisfiable:
            assert mode is GenerationMode.NEGATIVE  # nothing to negate (e.g. /health)
        except (Exception, BaseExceptionGroup) as exc:  # collect every operation's failure, then report all
            failures[f"{operation.label} ({mode})"] = str(exc)[:2000]
    # every operation of the schema, none skipped (issue 13: "over every operation")
    spec = fuzz_service["app"].openapi()
    http_methods = {"get", "put", "post", "delete", "patch", "head", "options"}
    assert n_ops == sum(len(set(item) & http_methods) for item in spec["paths"].values()) >= 19
    assert not failures, "\n\n".join(f"{k}:\n{v}" for k, v in failures.items())
