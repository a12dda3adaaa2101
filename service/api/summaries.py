"""One-line OpenAPI summaries written for people, by operation id.

FastAPI would title an operation after its function ("List Assets Route"); the
summaries here say what the operation does. :func:`apply_summaries` puts them into
the generated OpenAPI document (an operation's own ``summary=`` wins); a test
requires one for every operation.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI

__all__ = ["SUMMARIES", "apply_summaries"]

SUMMARIES: dict[str, str] = {
    "health": "Is the service up and its database answering?",
    "list_assets": "List the monitored installations",
    "get_asset": "Show one installation and its sensors",
    "create_asset": "Register an installation and its sensors",
    "update_asset": "Change an installation's description and its sensors' settings",
    "get_asset_trends": "Trend of one feature of an installation against its bands (paged)",
    "calibrate_asset": "Fit an installation's drivetrain model to its healthy recordings (job)",
    "list_alarms": "List alarms by state (active, acknowledged, cleared), asset, sensor and fault",
    "list_webhook_deliveries": "The webhook delivery log: each notification's outcome (admin)",
    "acknowledge_alarm": "Acknowledge an active alarm with a note",
    "create_recording": "Upload a trace and diagnose it",
    "list_recordings": "List uploaded recordings (filtered, paged)",
    "get_recording": "Show a recording with its extraction and diagnosis",
    "delete_recording": "Delete a recording with its diagnoses, features, cleared alarms and trace file",
    "delete_asset": "Delete an asset with all of its data",
    "delete_baseline": "Delete a baseline and the re-analysis judgements against it",
    "reanalyse_recordings": "Judge stored recordings again against a baseline (job)",
    "get_recording_ias": "Instantaneous angular speed of a recording",
    "get_recording_spectrum": "IAS amplitude spectrum of a recording",
    "list_diagnoses": "Diagnosis history (filtered, paged)",
    "get_diagnosis": "Show one diagnosis with its evidence",
    "simulate_baseline": "Build a baseline from simulation (job)",
    "baseline_from_recordings": "Build a baseline from normal recordings (job)",
    "commission_baseline": "Commission a baseline of an asset's sensor from its own healthy recordings (job)",
    "list_baselines": "List the baselines, newest first",
    "get_baseline": "Show a baseline with its bands",
    "activate_baseline": "Make a baseline the one its sensor is judged against",
    "list_jobs": "List recent jobs",
    "get_job": "Show a job's status, progress and result",
    "audit_store": "Check the trace store against the database (job)",
    "create_key": "Issue an API key (shown once)",
    "list_keys": "List API keys",
    "revoke_key": "Revoke an API key",
}

_METHODS = ("get", "put", "post", "delete", "patch", "head", "options", "trace")


def _generated(op: dict[str, Any]) -> bool:
    """True when the summary is FastAPI's title-cased function name (or missing)."""
    summary = op.get("summary")
    return not summary or summary.endswith(" Route") or summary.replace(" ", "_").lower() == op.get("operationId")


def apply_summaries(app: FastAPI) -> None:
    """Make ``app.openapi()`` carry :data:`SUMMARIES` where FastAPI would generate a title."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is not None:
            return app.openapi_schema
        schema = build()
        for item in schema.get("paths", {}).values():
            for method in _METHODS:
                op = item.get(method)
                if op is not None and _generated(op) and op.get("operationId") in SUMMARIES:
                    op["summary"] = SUMMARIES[op["operationId"]]
        app.openapi_schema = schema
        return schema

    app.openapi = openapi  # type: ignore[method-assign]
