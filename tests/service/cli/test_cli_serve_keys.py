"""``iasmon serve`` and ``iasmon keys create``: which database, which address (issue 13).

``keys create`` must not create a new, empty database silently (a key there would
not open the running service); both commands say which database they use.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner
from sqlalchemy import create_engine, func, select

from service.cli import app
from service.store.keys import hash_key
from service.store.models import ApiKey

runner = CliRunner()


@pytest.fixture
def data_dir(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    for var in ("DATABASE_URL", "TRACE_DIR", "HOST", "PORT"):
        monkeypatch.delenv(f"IASMON_{var}", raising=False)
    monkeypatch.setenv("IASMON_DATA_DIR", str(tmp_path / "site"))
    return tmp_path / "site"


def _keys(db: Path, secret: str) -> int:
    engine = create_engine(f"sqlite:///{db}")
    with engine.connect() as conn:
        n = conn.scalar(select(func.count()).select_from(ApiKey).where(ApiKey.key_hash == hash_key(secret)))
    engine.dispose()
    return int(n or 0)


class TestKeysCreate:
    def test_refuses_a_missing_database(self, data_dir: Path, monkeypatch: pytest.MonkeyPatch,
                                        tmp_path: Path) -> None:
        monkeypatch.chdir(tmp_path)
        res = runner.invoke(app, ["keys", "create", "--role", "writer"])
        assert res.exit_code == 2
        db = data_dir / "iasmon.db"
        assert f"database sqlite:///{db}" in res.stderr and "does not exist" in res.stderr
        assert "--create" in res.stderr
        assert not db.exists() and not (tmp_path / "data").exists()  # nothing created, here or there
        assert res.stdout == ""

    def test_create_flag_makes_the_database(self, data_dir: Path) -> None:
        res = runner.invoke(app, ["keys", "create", "--role", "reader", "--create"])
        assert res.exit_code == 0, res.stderr
        db = data_dir / "iasmon.db"
        assert f"iasmon: database sqlite:///{db}" in res.stderr
        secret = res.stdout.strip()
        assert _keys(db, secret) == 1

    def test_existing_database_from_another_folder(self, data_dir: Path, monkeypatch: pytest.MonkeyPatch,
                                                   tmp_path: Path) -> None:
        assert runner.invoke(app, ["keys", "create", "--role", "admin", "--create"]).exit_code == 0
        elsewhere = tmp_path / "elsewhere"
        elsewhere.mkdir()
        monkeypatch.chdir(elsewhere)
        res = runner.invoke(app, ["keys", "create", "--role", "writer"])
        assert res.exit_code == 0, res.stderr
        assert _keys(data_dir / "iasmon.db", res.stdout.strip()) == 1
        assert list(elsewhere.iterdir()) == []

    def test_refuses_a_file_without_the_schema(self, data_dir: Path) -> None:
        data_dir.mkdir(parents=True)
        engine = create_engine(f"sqlite:///{data_dir / 'iasmon.db'}")
        with engine.begin() as conn:
            conn.exec_driver_sql("CREATE TABLE other (x INTEGER)")
        engine.dispose()
        res = runner.invoke(app, ["keys", "create", "--role", "writer"])
        assert res.exit_code == 2 and "holds no iasmon schema" in res.stderr


class TestServe:
    @pytest.fixture
    def captured(self, monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
        import uvicorn

        seen: dict[str, Any] = {}
        monkeypatch.setattr(uvicorn, "run", lambda app, **kw: seen.update(kw))
        return seen

    def test_prints_database_and_trace_store(self, data_dir: Path, captured: dict[str, Any]) -> None:
        res = runner.invoke(app, ["serve"])
        assert res.exit_code == 0, res.stderr
        assert f"iasmon: database sqlite:///{data_dir / 'iasmon.db'}" in res.stderr
        assert f"iasmon: trace store {data_dir / 'traces'}" in res.stderr
        assert (captured["host"], captured["port"]) == ("127.0.0.1", 8000)

    def test_host_and_port_from_settings(self, data_dir: Path, captured: dict[str, Any],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
        monkeypatch.setenv("IASMON_HOST", "0.0.0.0")
        monkeypatch.setenv("IASMON_PORT", "8765")
        assert runner.invoke(app, ["serve"]).exit_code == 0
        assert (captured["host"], captured["port"]) == ("0.0.0.0", 8765)

    def test_options_override_settings(self, data_dir: Path, captured: dict[str, Any],
                                       monkeypatch: pytest.MonkeyPatch) -> None:
        monkeypatch.setenv("IASMON_PORT", "8765")
        assert runner.invoke(app, ["serve", "--port", "9001", "--host", "127.0.0.2"]).exit_code == 0
        assert (captured["host"], captured["port"]) == ("127.0.0.2", 9001)

    def test_bad_port_setting_exits_2(self, data_dir: Path, captured: dict[str, Any],
                                      monkeypatch: pytest.MonkeyPatch) -> None:
        monkeypatch.setenv("IASMON_PORT", "99999")
        res = runner.invoke(app, ["serve"])
        assert res.exit_code == 2 and "bad settings" in res.stderr and not captured


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
@pytest.mark.parametrize(("args", "want"), [
    ([], "iasmon serve"),
    (["PORT=8123"], "--port 8123"),
    (["PORT=8123", "HOST=0.0.0.0"], "--host 0.0.0.0 --port 8123"),
])
def test_make_serve_passes_port_and_host(args: list[str], want: str) -> None:
    root = Path(__file__).resolve().parents[3]
    done = subprocess.run(["make", "-s", "-n", "-C", str(root), "serve", *args], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    line = [ln for ln in done.stdout.splitlines() if "iasmon serve" in ln][-1]
    assert want in " ".join(line.split())
    if not args:
        assert "--port" not in line and "--host" not in line
