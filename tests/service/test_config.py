"""Settings: defaults, IASMON_* variables, unsafe defaults refused in production."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import ValidationError

from service.config import Settings


class TestSettings:
    def test_defaults(self, monkeypatch: pytest.MonkeyPatch) -> None:
        for var in ("DATABASE_URL", "TRACE_DIR", "MAX_UPLOAD_BYTES", "WORKERS", "ENVIRONMENT"):
            monkeypatch.delenv(f"IASMON_{var}", raising=False)
        s = Settings()
        assert s.database_url == "sqlite:///data/iasmon.db"
        assert s.max_upload_bytes == 256 * 1024 * 1024
        assert s.workers == 1
        assert s.environment == "development"
        assert s.is_sqlite

    def test_environment_variables(self, monkeypatch: pytest.MonkeyPatch) -> None:
        monkeypatch.setenv("IASMON_DATABASE_URL", "postgresql+psycopg://u@h:5432/db")
        monkeypatch.setenv("IASMON_TRACE_DIR", "/srv/traces")
        monkeypatch.setenv("IASMON_MAX_UPLOAD_BYTES", "1048576")
        monkeypatch.setenv("IASMON_WORKERS", "3")
        s = Settings()
        assert s.database_url == "postgresql+psycopg://u@h:5432/db"
        assert s.trace_dir == Path("/srv/traces")
        assert s.max_upload_bytes == 1048576
        assert s.workers == 3
        assert not s.is_sqlite

    @pytest.mark.parametrize(
        ("var", "value"),
        [("IASMON_WORKERS", "0"), ("IASMON_MAX_UPLOAD_BYTES", "-1"), ("IASMON_ENVIRONMENT", "x")],
    )
    def test_bad_values_refused(self, monkeypatch: pytest.MonkeyPatch, var: str, value: str) -> None:
        monkeypatch.setenv(var, value)
        with pytest.raises(ValidationError):
            Settings()

    def test_production_refuses_default_database(self, monkeypatch: pytest.MonkeyPatch) -> None:
        monkeypatch.delenv("IASMON_DATABASE_URL", raising=False)
        monkeypatch.setenv("IASMON_ENVIRONMENT", "production")
        with pytest.raises(ValidationError, match="IASMON_DATABASE_URL"):
            Settings()

    def test_production_with_explicit_settings(self, monkeypatch: pytest.MonkeyPatch) -> None:
        monkeypatch.setenv("IASMON_ENVIRONMENT", "production")
        monkeypatch.setenv("IASMON_DATABASE_URL", "postgresql+psycopg://u@h/db")
        monkeypatch.setenv("IASMON_TRACE_DIR", "/srv/traces")
        assert Settings().environment == "production"
