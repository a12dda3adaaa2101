"""Setup in the browser: create and edit an asset, list, build and activate baselines, follow jobs,
and the alarm history.

Pages (``GET``) render server-side like the others. The forms on them are sent by the page
script as JSON with the session's CSRF token in ``X-CSRF-Token`` (writer role), and every
answer is JSON — ``{"url"}`` to go to, or the job's view to follow — or an RFC 9457 problem
body (the API's: the same codes, ``field`` naming the input), whose ``detail`` the page shows
as a sentence beside the form. Nothing is written when a request is refused.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, TypeVar

from fastapi import APIRouter, Path, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response
from pydantic import BaseModel, ConfigDict, ValidationError

from diagnostics import SENSOR_PRESETS
from service.errors import Forbidden, InvalidInput, ServiceError
from service.intake.baselines import submit_simulation
from service.intake.commission import COMMISSION_KIND
from service.jobs.queue import JobQueue
from service.schemas import (
    PARAMETER_SET_NAMES,
    AssetCreate,
    AssetUpdate,
    BaselineSimulate,
    BaselineSummary,
    JobPublic,
    preset_defaults,
)
from service.store.alarms import ALARM_FAULTS, ALARM_STATES, alarm_history, alarm_public
from service.store.assets import asset_public, create_asset, find_asset, list_assets, update_asset
from service.store.baselines import (
    activate_baseline,
    baseline_coverage,
    baseline_summary,
    list_baselines,
)
from service.store.jobs import get_job, job_public
from service.ui.deps import CurrentUser, ScriptUser, SessionsDep, SettingsDep
from service.ui.pages import RANK, error_page, html_page, need_role
from service.ui.session import UiSession, csrf_ok

__all__ = ["job_view", "router"]

router = APIRouter(prefix="/ui", include_in_schema=False)
AssetName = Annotated[str, Path(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")]
RowId = Annotated[int, Path(ge=1, le=2**31 - 1)]
M = TypeVar("M", bound=BaseModel)
#: The jobs a page may follow (baseline builds).
BASELINE_JOBS = ("baseline-simulate", "baseline-from-recordings", COMMISSION_KIND)


async def _script_body(request: Request, user: UiSession, model: type[M]) -> M:
    """The JSON body of a page script's request as ``model``, after the CSRF and writer checks.

    403 without the session's token or below the writer role; 422 (the API's problem body,
    ``field`` naming the input) for a body that does not validate.
    """
    if not csrf_ok(user.csrf, request.headers.get("x-csrf-token")):
        raise Forbidden("the form's CSRF token is missing or wrong; reload the page")
    need_role(user, "writer")
    try:
        data = await request.json()
    except ValueError as exc:
        raise InvalidInput("the form must be sent as JSON") from exc
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise RequestValidationError(exc.errors(include_url=False, include_context=False),
                                     body=None) from None


def _presets() -> dict[str, dict[str, Any]]:
    return {name: preset_defaults(name) for name in SENSOR_PRESETS}


# --- assets --------------------------------------------------------------------------------------------


@router.get("/new-asset", response_class=HTMLResponse)
def new_asset_page(user: CurrentUser) -> Response:
    """The form that registers an asset with its sensors (a preset fills each sensor's pulses)."""
    if RANK[user.role] < RANK["writer"]:
        return error_page(user, Forbidden(f"creating an asset needs the writer role; you are {user.role}"))
    return html_page("asset_form.html", user=user, mode="new", asset=None, presets=_presets(),
                     parameter_sets=PARAMETER_SET_NAMES)


@router.post("/new-asset")
async def new_asset(request: Request, user: ScriptUser, sessions: SessionsDep) -> JSONResponse:
    """Create the asset (writer, CSRF in ``X-CSRF-Token``): 201 ``{"url"}`` of its page."""
    body = await _script_body(request, user, AssetCreate)
    with sessions.begin() as db:
        create_asset(session=db, data=body)
    return JSONResponse({"url": f"/ui/assets/{body.name}"}, status_code=201)


@router.get("/assets/{asset}/edit", response_class=HTMLResponse)
def edit_asset_page(user: CurrentUser, sessions: SessionsDep, asset: AssetName) -> Response:
    """The form that changes an asset's description and its sensors' settings."""
    try:
        if RANK[user.role] < RANK["writer"]:
            raise Forbidden(f"editing an asset needs the writer role; you are {user.role}")
        with sessions() as db:
            pub = asset_public(session=db, asset=find_asset(session=db, name=asset, field=None))
    except ServiceError as exc:
        return error_page(user, exc)
    return html_page("asset_form.html", user=user, mode="edit", asset=pub, presets=_presets(),
                     parameter_sets=PARAMETER_SET_NAMES)


@router.post("/assets/{asset}/edit")
async def edit_asset(request: Request, user: ScriptUser, sessions: SessionsDep, asset: AssetName) -> JSONResponse:
    """Apply the changes (writer, CSRF in ``X-CSRF-Token``): ``{"url"}`` of the asset's page."""
    body = await _script_body(request, user, AssetUpdate)
    with sessions.begin() as db:
        update_asset(session=db, name=asset, data=body)
    return JSONResponse({"url": f"/ui/assets/{asset}"})


# --- baselines -----------------------------------------------------------------------------------------


def operating_point(b: BaselineSummary) -> str:
    """The conditions a baseline holds for, as a sentence (drivetrain, load, backlash; or its recordings)."""
    prov = b.provenance or {}
    if b.source == "simulation":
        op = prov.get("operating_point") or {}
        params = prov.get("asset_params") or {}
        model = params.get("parameter_set") if isinstance(params.get("parameter_set"), str) else None
        if isinstance(params.get("parameters"), dict):
            model = "the asset's calibrated"
        elif isinstance(params.get("parameters"), str):
            model = params["parameters"]
        variants = prov.get("variants")
        return (f"simulated, {model or 'paper'} drivetrain; mean load {op.get('mean_load', 'none')}, "
                f"backlash {float(op.get('backlash_um', 0.0)):g} µm"
                + (f"; {variants} variants per speed" if variants else ""))
    ids = prov.get("recording_ids") or []
    what = "commissioned from" if prov.get("commissioning") else "built from"
    return f"{what} {len(ids)} of the machine's own recordings" if ids else "from the machine's own recordings"


def coverage_text(cov: dict[str, Any]) -> str:
    """:func:`~service.store.baselines.baseline_coverage` as a sentence."""
    grid, rng = cov["grid_hz"], cov["range_hz"]
    if rng is None:
        return "no speed grid"
    return (f"{rng[0]:.3g}–{rng[1]:.3g} Hz crank, {len(grid)} grid speed{'s' if len(grid) != 1 else ''} "
            f"({', '.join(f'{g:.3g}' for g in grid)} Hz)")


@router.get("/baselines", response_class=HTMLResponse)
def baselines_page(
    user: CurrentUser,
    sessions: SessionsDep,
    asset: Annotated[str | None, Query(max_length=100)] = None,
    sensor: Annotated[str | None, Query(max_length=100)] = None,
) -> Response:
    """Every baseline with its operating point and coverage; activate one, or build one from simulation."""
    try:
        with sessions() as db:
            rows = list_baselines(session=db, asset=asset or None, sensor=(sensor or None) if asset else None,
                                  limit=200)
            listed = []
            for r in rows:
                s = baseline_summary(session=db, row=r)
                cov = baseline_coverage(session=db, row=r)
                listed.append({"id": s.id, "asset": s.asset, "sensor": s.sensor, "source": s.source,
                               "active": s.active, "created_at": s.created_at, "job_id": s.job_id,
                               "operating_point": operating_point(s),
                               "coverage": {**cov, "text": coverage_text(cov)}})
            assets = [asset_public(session=db, asset=a) for a in list_assets(session=db)]
    except ServiceError as exc:
        return error_page(user, exc)
    return html_page("baselines.html", user=user, baselines=listed, assets=assets, asset=asset or "",
                     sensor=sensor or "", can_write=RANK[user.role] >= RANK["writer"])


@router.post("/baselines/simulate")
async def simulate(request: Request, user: ScriptUser, settings: SettingsDep, sessions: SessionsDep) -> JSONResponse:
    """Start building a baseline from simulation (writer, CSRF): 202 with the job to follow."""
    body = await _script_body(request, user, BaselineSimulate)
    with sessions.begin() as db:
        job = submit_simulation(session=db, settings=settings, body=body)
    jobs: JobQueue = request.app.state.jobs
    jobs.enqueue(job.id, job.kind)
    with sessions() as db:
        view = job_view(job_public(get_job(session=db, job_id=job.id)))
    return JSONResponse(view, status_code=202)


class _Activate(BaseModel):
    model_config = ConfigDict(extra="forbid")

    force: bool = False


@router.post("/baselines/{baseline_id}/activate")
async def activate(request: Request, user: ScriptUser, sessions: SessionsDep, baseline_id: RowId) -> JSONResponse:
    """Activate a baseline (writer, CSRF): ``{"url"}`` of the list, or 409 ``baseline-coverage`` with the
    sentence saying which speeds the active one covers that this one does not."""
    body = await _script_body(request, user, _Activate)
    with sessions.begin() as db:
        row = activate_baseline(session=db, baseline_id=baseline_id, force=body.force)
        s = baseline_summary(session=db, row=row)
    return JSONResponse({"url": f"/ui/baselines?asset={s.asset}&sensor={s.sensor}", "id": s.id, "active": True})


def job_view(row: JobPublic) -> dict[str, Any]:
    """A job as a page shows it: status, progress 0–1, a sentence, and the baseline it built."""
    result = row.result or {}
    bid = result.get("baseline_id")
    if row.status == "succeeded":
        sentence = f"Done: baseline #{bid}" if bid else "Done"
        if result.get("activated"):
            sentence += ", now active."
        elif result.get("activation_refused"):
            sentence += f", stored as a candidate, not activated: {result['activation_refused']}"
        elif bid:
            sentence += ", stored as a candidate (activate it from the baseline list)."
    elif row.status == "failed":
        sentence = f"Failed: {row.error or 'no reason recorded'}"
    elif row.status == "running":
        sentence = f"Running: {100 * float(row.progress or 0.0):.0f} % done."
    else:
        sentence = "Queued: waiting for a worker."
    return {"id": row.id, "kind": row.kind, "status": row.status, "progress": float(row.progress or 0.0),
            "sentence": sentence, "baseline_id": bid,
            "baseline_url": f"/ui/baselines/{bid}" if bid else None,
            "status_url": f"/ui/jobs/{row.id}"}


@router.get("/jobs/{job_id}")
def job_status(user: ScriptUser, sessions: SessionsDep, job_id: RowId) -> JSONResponse:
    """A baseline job's state for the page script to follow (any role): :func:`job_view`."""
    with sessions() as db:
        row = get_job(session=db, job_id=job_id)
        if row.kind not in BASELINE_JOBS:
            raise InvalidInput(f"job {job_id} is not a baseline job", field="job_id")
        return JSONResponse(job_view(job_public(row)), headers={"Cache-Control": "no-store"})


# --- alarm history -------------------------------------------------------------------------------------


@router.get("/alarms", response_class=HTMLResponse)
def alarms_page(
    user: CurrentUser,
    sessions: SessionsDep,
    state: Annotated[Literal["", "active", "acknowledged", "cleared"], Query()] = "",
    asset: Annotated[str, Query(max_length=100)] = "",
    fault: Annotated[Literal["", "misfire", "crack"], Query()] = "",
) -> Response:
    """Every alarm, cleared ones included, filtered by state, asset and fault; who acknowledged and when."""
    try:
        with sessions() as db:
            rows = alarm_history(session=db, state=state or None, asset=asset or None, fault=fault or None,
                                 limit=500)
            alarms = [alarm_public(session=db, alarm=a) for a in rows]
            assets = [a.name for a in list_assets(session=db)]
    except ServiceError as exc:
        return error_page(user, exc)
    return html_page("alarms.html", user=user, alarms=alarms, assets=assets, states=ALARM_STATES,
                     faults=ALARM_FAULTS, state=state, asset=asset, fault=fault, back="/ui/alarms",
                     can_write=RANK[user.role] >= RANK["writer"], history=True)
