"""Trends benchmark: GET /api/v1/assets/{asset}/trends over 100 000 stored diagnoses (issue 14).

Runs the real service (``iasmon serve`` in a subprocess, as benchmarks/bench_service.py does) on a
fresh PostgreSQL schema (or ``--sqlite``), stores 100 000 diagnoses of the reference asset's two
sensors over one year with findings and components shaped like the service's (misfire 0.5x and 1x,
crack sideband_index, 20 component amplitudes) and their trend rows (``diagnosis_features``, 23 per
diagnosis, as the upload path writes them), and prints p50/p95 of four query shapes against the
target p95 <= 100 ms on PostgreSQL; reference: GET /health (one database round trip) in the same run.

Usage: ``python benchmarks/bench_trends.py [--database-url URL | --sqlite] [--quick]``.
"""

from __future__ import annotations

import datetime as dt
import sys
import time
from pathlib import Path

import httpx
import numpy as np
from sqlalchemy import insert, make_url, select, text

sys.path.insert(0, str(Path(__file__).absolute().parent))
from bench_service import ASSET, FS_HZ, ROOT, bench_arguments, make_key, pct, served_database

sys.path.insert(0, str(ROOT))
from service.store.db import make_engine, make_session_factory
from service.store.models import Asset, Diagnosis, DiagnosisFeature, Recording, Sensor
from service.store.trends import feature_rows

LABELS = [f"{k / 2:g}x" for k in range(1, 11)] + [f"{n}fd" for n in range(1, 11)]
TARGET_S = 0.100


def finding(rule: str, feature: str, value: float, lo: float, hi: float, direction: str) -> dict:
    margin = 0.25 * (hi - lo)
    thr = lo - margin if direction == "below" else hi + margin
    return {"rule": rule, "feature": feature, "value": value,
            "band": {"min": lo, "max": hi, "mean": (lo + hi) / 2, "std": (hi - lo) / 4, "count": 20},
            "margin": margin, "threshold": thr, "direction": direction,
            "exceeded": value < thr if direction == "below" else value > thr, "severity": None}


def seed(database_url: str, n: int) -> float:
    engine = make_engine(database_url)
    sessions = make_session_factory(engine)
    rng = np.random.default_rng(7)
    with sessions() as s:
        asset_id = s.scalars(select(Asset.id).where(Asset.name == ASSET)).one()
        sensor_ids = list(s.scalars(select(Sensor.id).where(Sensor.asset_id == asset_id)))
    t_end = dt.datetime(2026, 12, 1, tzinfo=dt.UTC)
    t0 = time.perf_counter()
    batch = 5_000
    for start in range(0, n, batch):
        m = min(batch, n - start)
        offs = rng.uniform(0, 365 * 86400, m)
        sens = rng.choice(sensor_ids, m)
        half = rng.normal(100.0, 3.0, m)
        times = [t_end - dt.timedelta(seconds=float(o)) for o in offs]
        with sessions.begin() as s:
            rec_ids = s.scalars(insert(Recording).returning(Recording.id), [
                {"asset_id": asset_id, "sensor_id": int(sens[i]), "sha256": f"{start + i:064x}",
                 "size_bytes": 16_000_000, "filename": "", "format": "npy", "sample_rate_hz": FS_HZ,
                 "recorded_at": times[i], "uploaded_at": times[i], "note": "", "extraction": {}}
                for i in range(m)]).all()
            diags = [
                {"recording_id": rec_ids[i], "asset_id": asset_id, "sensor_id": int(sens[i]), "baseline_id": None,
                 "verdict": "normal" if half[i] > 92 else "misfire", "crack_hz": 20.0,
                 "findings": [finding("misfire", "0.5x", float(half[i]), 94.0, 106.0, "below"),
                              finding("misfire", "1x", 0.05, 0.03, 0.07, "above"),
                              finding("crack", "sideband_index", 0.0, 0.0, 0.01, "above")],
                 "detail": {"verdict": "normal", "crank_hz": 20.0, "ripple_index": 0.01, "reason": None,
                            "warnings": [], "components": {lab: float(rng.uniform(0, 5)) for lab in LABELS}},
                 "recorded_at": times[i], "created_at": times[i]}
                for i in range(m)]
            ids = s.scalars(insert(Diagnosis).returning(Diagnosis.id), diags).all()
            # the trend rows the upload path writes with each diagnosis (service.intake.ingest)
            s.execute(insert(DiagnosisFeature), [
                r for did, d in zip(ids, diags, strict=True) for r in feature_rows(
                    diagnosis_id=did, sensor_id=d["sensor_id"], recording_id=d["recording_id"],
                    verdict=d["verdict"], recorded_at=d["recorded_at"], findings=d["findings"], detail=d["detail"])])
    with engine.begin() as c:
        if engine.dialect.name == "postgresql":
            c.execute(text("ANALYZE diagnoses"))
            c.execute(text("ANALYZE diagnosis_features"))
    engine.dispose()
    return time.perf_counter() - t0


def bench(url: str, headers: dict[str, str], queries: int) -> bool:
    path = f"/api/v1/assets/{ASSET}/trends"
    base = {"sensor": "driven-encoder", "feature": "0.5x"}
    shapes = {
        "first 1000 of a year": {**base, "limit": 1000},
        "one-month window (<=1000)": {**base, "since": "2026-06-01T00:00:00+00:00",
                                      "until": "2026-07-01T00:00:00+00:00", "limit": 1000},
        "one-week window, 1x": {**base, "feature": "1x", "since": "2026-06-01T00:00:00+00:00",
                                "until": "2026-06-08T00:00:00+00:00"},
    }
    with httpx.Client(base_url=url, headers=headers, timeout=30) as c:
        first = c.get(path, params=shapes["first 1000 of a year"]).json()
        shapes["page 2 via cursor"] = {**shapes["first 1000 of a year"], "cursor": first["next_cursor"]}
        ref = []
        for _ in range(queries):
            t = time.perf_counter()
            c.get("/health")
            ref.append(time.perf_counter() - t)
        all_t: list[float] = []
        print(f"  {'query':28s} {'p50 ms':>8s} {'p95 ms':>8s} {'points':>6s}")
        for name, params in shapes.items():
            ts = []
            for _ in range(queries):
                t = time.perf_counter()
                r = c.get(path, params=params)
                ts.append(time.perf_counter() - t)
                assert r.status_code == 200, r.text
            all_t += ts
            print(f"  {name:28s} {pct(ts, 50) * 1e3:8.1f} {pct(ts, 95) * 1e3:8.1f} {r.json()['count']:6d}")
    p95 = pct(all_t, 95)
    met = p95 <= TARGET_S
    print(f"  all shapes: p50 {pct(all_t, 50) * 1e3:.1f} ms, p95 {p95 * 1e3:.1f} ms "
          f"(target p95 <= {TARGET_S * 1e3:.0f} ms) -> {'MET' if met else 'NOT MET'}")
    print(f"  reference GET /health: p50 {pct(ref, 50) * 1e3:.1f} ms; "
          f"ratio trends/health p50 = {pct(all_t, 50) / pct(ref, 50):.1f}")
    return met


def main() -> None:
    args = bench_arguments(__doc__.splitlines()[0])
    rows, queries = (20_000, 30) if args.quick else (100_000, 100)
    with served_database(args) as (database_url, server, _tmp):
        headers = make_key(database_url, role="reader")
        print(f"iasmon trends benchmark — {make_url(database_url).get_backend_name()}, uvicorn on localhost")
        print(f"trends: {rows} diagnoses (+ recordings) inserted in {seed(database_url, rows):.1f} s")
        bench(server.url, headers, queries)


if __name__ == "__main__":
    main()
