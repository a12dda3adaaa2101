"""The engineer's web pages under ``/ui`` (server-rendered Jinja2, plots drawn with uPlot).

Sign-in with an API key (``POST /ui/login``, form field ``api_key``) sets a signed
session cookie (:mod:`service.ui.session`); roles are the key's, as for the API:
a reader sees everything, a writer also uploads and acknowledges alarms. Every
form carries the session's CSRF token and a POST without it is refused (403).
Pages: ``/ui/`` (fleet), ``/ui/recordings/{id}`` (report), ``/ui/assets/{asset}``
(history, speed and margin trends, upload, commissioning), ``/ui/baselines/{id}`` (bands and
thresholds against speed); the setup pages (new and edited assets, the baseline list, jobs, the
alarm history) are :mod:`service.ui.setup`'s.
"""

from __future__ import annotations

import datetime as dt
from contextlib import nullcontext
from typing import Annotated, Any

from fastapi import APIRouter, Form, Path, Query, Request
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse, Response
from pydantic import ValidationError
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from service.config import LOGIN_CSRF_COOKIE, SESSION_COOKIE
from service.errors import Forbidden, InvalidInput, ServiceError, Unauthorized
from service.intake.admission import AnalysisGate, admitted_trace, analysis_gate
from service.intake.commission import submit_commission
from service.intake.ingest import ingest, parse_form, upload_analyser
from service.intake.problems import library_status, problem_for, problem_response
from service.intake.upload import parse_upload
from service.jobs.queue import JobQueue
from service.pipeline import analysis
from service.pipeline.figures import calibration_view, report_figures
from service.pipeline.machine_signatures import stated_sentences
from service.schemas import AssetCommission
from service.store.alarms import acknowledge_alarm, alarm_public, caveat_alarm_sentence, open_alarms
from service.store.assets import asset_public, find_asset, list_assets, sensors_of
from service.store.baselines import baseline_data, baseline_summary, get_baseline
from service.store.db import DatabaseError, transient_error, unavailable
from service.store.diagnoses import (
    latest_sensor_diagnosis,
    latest_upload_diagnosis,
    recent_upload_diagnoses,
    recent_upload_findings,
    rejudgements,
)
from service.store.jobs import get_job
from service.store.keys import KEY_PREFIX_LENGTH, authenticate
from service.store.recordings import get_recording, read_options, recording_place, trace_path
from service.store.sessions import end_session, login_retry_after_s, open_session, record_login_failure
from service.store.traces import TraceStore
from service.store.trends import MAX_TREND_LIMIT, feature_unit, has_trend, list_trend
from service.store.webhooks import list_deliveries, record_deliveries
from service.ui.deps import CurrentUser, NotifierDep, ScriptUser, SessionsDep, SettingsDep, StoreDep, signed_in
from service.ui.render import env, report_context
from service.ui.session import UiSession, csrf_ok, new_csrf, sign_token

__all__ = ["CSP", "RANK", "error_page", "html_page", "need_role", "router"]

router = APIRouter(prefix="/ui", include_in_schema=False)

#: Every script, style, image and request of a page comes from the service itself.
CSP = ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
       "connect-src 'self'; form-action 'self'; frame-ancestors 'none'; base-uri 'none'")
_RANK = {"reader": 0, "writer": 1, "admin": 2}
#: Trend features always shown; the crack features are added from the diagnoses' findings.
BASE_TREND_FEATURES = ("0.5x", "1x")


def _html(template: str, status: int = 200, **context: Any) -> HTMLResponse:
    body = env().get_template(template).render(**context)
    return HTMLResponse(body, status_code=status, headers={"Content-Security-Policy": CSP,
                                                           "X-Content-Type-Options": "nosniff",
                                                           "Cache-Control": "no-store"})


def _error(user: UiSession | None, exc: ServiceError) -> HTMLResponse:
    return _html("error.html", status=exc.status, user=user, title=exc.title, detail=exc.detail)


def _need(user: UiSession, role: str) -> None:
    if _RANK.get(user.role, -1) < _RANK[role]:
        raise Forbidden(f"this needs the {role} role; you are signed in as {user.role}")


#: The page helpers the setup pages share (:mod:`service.ui.setup`).
RANK, html_page, error_page, need_role = _RANK, _html, _error, _need


# --- sign-in -------------------------------------------------------------------------------------------


@router.get("/login", response_class=HTMLResponse)
def login_form(request: Request, settings: SettingsDep) -> HTMLResponse:
    """The sign-in form (sets the double-submit CSRF cookie of the form)."""
    token = new_csrf()
    resp = _html("login.html", user=None, csrf=token, error=None)
    resp.set_cookie(LOGIN_CSRF_COOKIE, token, max_age=3600, httponly=True, samesite="strict", path="/ui",
                    secure=settings.environment == "production")
    return resp


@router.post("/login")
def login(
    request: Request,
    settings: SettingsDep,
    sessions: SessionsDep,
    api_key: Annotated[str, Form(max_length=200)] = "",
    csrf_token: Annotated[str, Form(max_length=200)] = "",
) -> Response:
    """Check the key and the form's CSRF token; 303 to ``/ui/`` with the session cookie.

    Rate-limited: after ``IASMON_LOGIN_MAX_FAILURES`` refused sign-ins within
    ``IASMON_LOGIN_WINDOW_S`` from this client address, or with this key prefix, further
    attempts (right keys too) answer 429 with ``Retry-After`` until the window has moved on.
    """
    if not csrf_ok(request.cookies.get(LOGIN_CSRF_COOKIE), csrf_token):
        return _html("error.html", status=403, user=None, title="Forbidden",
                     detail="the sign-in form's CSRF token is missing or wrong; reload the sign-in page")
    client = request.client.host if request.client is not None else "unknown"
    prefix = api_key.strip()[:KEY_PREFIX_LENGTH]
    with sessions() as db:
        wait_s = login_retry_after_s(session=db, client=client, key_prefix=prefix,
                                     max_failures=settings.login_max_failures, window_s=settings.login_window_s)
    if wait_s is not None:
        resp = _html("login.html", status=429, user=None, csrf=request.cookies.get(LOGIN_CSRF_COOKIE),
                     error=f"too many failed sign-ins: try again in {wait_s} s")
        resp.headers["Retry-After"] = str(wait_s)
        return resp
    try:
        with sessions() as db:
            key = authenticate(session=db, secret=api_key.strip())
            key_id, role = key.id, key.role
    except Unauthorized:
        with sessions.begin() as db:
            record_login_failure(session=db, client=client, key_prefix=prefix, window_s=settings.login_window_s)
        token = new_csrf()
        resp = _html("login.html", status=401, user=None, csrf=token, error="unknown or revoked API key")
        resp.set_cookie(LOGIN_CSRF_COOKIE, token, max_age=3600, httponly=True, samesite="strict", path="/ui",
                        secure=settings.environment == "production")
        return resp
    with sessions.begin() as db:
        sid = open_session(session=db, key_id=key_id, max_age_s=settings.session_max_age_s)
    expires = int(dt.datetime.now(dt.UTC).timestamp()) + settings.session_max_age_s
    cookie = sign_token(settings.session_secret, UiSession(key_id=key_id, role=role, expires_at=expires,
                                                           csrf=new_csrf(), sid=sid))
    ok = RedirectResponse("/ui/", status_code=303)
    ok.set_cookie(SESSION_COOKIE, cookie, max_age=settings.session_max_age_s, httponly=True,
                  samesite="strict", secure=settings.environment == "production", path="/")
    ok.delete_cookie(LOGIN_CSRF_COOKIE, path="/ui")
    return ok


@router.post("/logout")
def logout(
    request: Request, sessions: SessionsDep, csrf_token: Annotated[str, Form(max_length=200)] = ""
) -> Response:
    """End the session on the server (CSRF-checked): its cookie opens nothing any more; 303 to sign-in."""
    user = signed_in(request)
    if user is not None and not csrf_ok(user.csrf, csrf_token):
        return _error(user, Forbidden("the form's CSRF token is missing or wrong"))
    if user is not None:
        with sessions.begin() as db:
            end_session(session=db, sid=user.sid)
    resp = RedirectResponse("/ui/login", status_code=303)
    resp.delete_cookie(SESSION_COOKIE, path="/")
    return resp


# --- fleet ---------------------------------------------------------------------------------------------


@router.get("/", response_class=HTMLResponse)
def fleet(user: CurrentUser, sessions: SessionsDep) -> Response:
    """Every asset, its sensors, active baseline, latest verdict per sensor, active alarms."""
    with sessions() as db:
        assets = []
        for a in list_assets(session=db):
            sensors = []
            for s in sensors_of(session=db, asset_id=a.id):
                d = latest_sensor_diagnosis(db, sensor_id=s.id)
                sensors.append({"name": s.name, "preset": s.preset, "location": s.location,
                                "baseline_id": s.active_baseline_id,
                                "verdict": None if d is None else d.verdict,
                                "recorded_at": None if d is None else d.recorded_at,
                                "uploaded_at": None if d is None else d.created_at,
                                "recording_id": None if d is None else d.recording_id})
            assets.append({"name": a.name, "description": a.description, "sensors": sensors})
        alarms = [alarm_public(session=db, alarm=al) for al in open_alarms(session=db)]
        # the webhook delivery log, for admins (as GET /api/v1/webhooks/deliveries)
        deliveries = list_deliveries(session=db, limit=20) if user.role == "admin" else None
    return _html("fleet.html", user=user, assets=assets, alarms=alarms, can_write=_RANK[user.role] >= 1,
                 deliveries=deliveries)


@router.post("/alarms/{alarm_id}/acknowledge")
def acknowledge(
    user: CurrentUser,
    settings: SettingsDep,
    sessions: SessionsDep,
    notifier: NotifierDep,
    alarm_id: Annotated[int, Path(ge=1, le=2**31 - 1)],
    csrf_token: Annotated[str, Form(max_length=200)] = "",
    note: Annotated[str, Form(max_length=2000)] = "",
    back: Annotated[str, Form(max_length=200)] = "/ui/",
) -> Response:
    """Acknowledge an alarm from the fleet or asset page (writer, CSRF-checked)."""
    try:
        if not csrf_ok(user.csrf, csrf_token):
            raise Forbidden("the form's CSRF token is missing or wrong")
        _need(user, "writer")
        with sessions.begin() as db:
            _, event = acknowledge_alarm(session=db, alarm_id=alarm_id, key_id=user.key_id,
                                         note=note.replace("\x00", ""))
            deliveries = record_deliveries(session=db, events=[event], urls=settings.webhook_url_list)
    except ServiceError as exc:
        return _error(user, exc)
    notifier.dispatch(deliveries)
    target = back if back.startswith("/ui/") and "//" not in back else "/ui/"
    return RedirectResponse(target, status_code=303)


# --- recording report ----------------------------------------------------------------------------------


def recording_report(db: Session, store: TraceStore, recording_id: int,
                     gate: AnalysisGate | None = None, alarm_on_caveated: bool | None = None) -> dict[str, Any]:
    """The report context of a stored recording (figures recomputed from its raw trace, admitted by
    ``gate``); with ``alarm_on_caveated`` (the setting), a caveated verdict also says what it did to
    the alarms."""
    rec = get_recording(session=db, recording_id=recording_id)
    asset, sensor = recording_place(session=db, recording=rec)
    diag = latest_upload_diagnosis(db, recording_id=rec.id)
    findings = list(diag.findings) if diag is not None else []
    detail = dict(diag.detail) if diag is not None else {}
    baseline = None
    if diag is not None and diag.baseline_id is not None:
        b = baseline_summary(session=db, row=get_baseline(session=db, baseline_id=diag.baseline_id))
        baseline = {"id": b.id, "url": f"/ui/baselines/{b.id}", "source": b.source, "asset": b.asset,
                    "sensor": b.sensor, "created_at": b.created_at, "active": b.active}
    figures, error = None, None
    try:
        path = trace_path(store=store, recording=rec)
        with (admitted_trace(gate, path, f"recording {rec.id}") if gate is not None else nullcontext(None)) as admit:
            figures = report_figures(path, spec=analysis.sensor_spec(sensor, asset),
                                     options=read_options(rec),  # type: ignore[arg-type]
                                     findings=findings, admit=admit)
    except ServiceError as exc:
        error = exc.detail
    except Exception as exc:  # a library domain error on a stored trace: show the report without plots
        error = f"the figures cannot be drawn: {exc}"
    # the judgements of re-analyses against other baselines, newest first (shown beside, never instead)
    rejudged = [{"baseline_id": d.baseline_id, "verdict": d.verdict, "job_id": d.job_id, "created_at": d.created_at}
                for d in rejudgements(db, recording_id=rec.id, limit=20)]
    return {**report_context(
        title=f"Recording {rec.id} — {asset.name} / {sensor.name}",
        verdict=diag.verdict if diag is not None else "no-baseline",
        crank_hz=diag.crank_hz if diag is not None else None, findings=findings, detail=detail,
        figures=figures, figures_error=error, baseline=baseline,
        recording={"id": rec.id, "asset": asset.name, "sensor": sensor.name, "recorded_at": rec.recorded_at,
                   "uploaded_at": rec.uploaded_at, "filename": rec.filename, "sha256": rec.sha256,
                   "size_bytes": rec.size_bytes, "format": rec.format, "sample_rate_hz": rec.sample_rate_hz},
        download_url=f"/ui/recordings/{rec.id}/trace",
        alarm_note=None if alarm_on_caveated is None else caveat_alarm_sentence(alarm_on_caveated),
    ), "rejudged": rejudged}


@router.get("/recordings/{recording_id}", response_class=HTMLResponse)
def recording_page(user: CurrentUser, sessions: SessionsDep, store: StoreDep, settings: SettingsDep,
                   recording_id: Annotated[int, Path(ge=1, le=2**31 - 1)]) -> Response:
    """The diagnosis report of one recording (without its figures, saying why, while the analyses are full)."""
    try:
        with sessions() as db:
            report = recording_report(db, store, recording_id, analysis_gate(settings),
                                      alarm_on_caveated=settings.alarm_on_caveated)
    except ServiceError as exc:
        return _error(user, exc)
    return _html("recording.html", user=user, report=report)


@router.get("/recordings/{recording_id}/trace")
def recording_trace(user: CurrentUser, sessions: SessionsDep, store: StoreDep,
                    recording_id: Annotated[int, Path(ge=1, le=2**31 - 1)]) -> Response:
    """Download the raw trace as uploaded."""
    try:
        with sessions() as db:
            rec = get_recording(session=db, recording_id=recording_id)
            path = trace_path(store=store, recording=rec)
            ext = f".{rec.format}" if rec.format else ""
    except ServiceError as exc:
        return _error(user, exc)
    return FileResponse(path, media_type="application/octet-stream",
                        filename=f"recording-{recording_id}-{rec.sha256[:12]}{ext}")


# --- asset history -------------------------------------------------------------------------------------


def _day(value: str | None, name: str) -> dt.datetime | None:
    if not value:
        return None
    try:
        return dt.datetime.fromisoformat(value).replace(tzinfo=dt.UTC) if len(value) == 10 else \
            dt.datetime.fromisoformat(value).astimezone(dt.UTC)
    except ValueError as exc:
        raise InvalidInput(f"{name} must be a date (YYYY-MM-DD)", field=name) from exc


@router.get("/assets/{asset}", response_class=HTMLResponse)
def asset_page(
    user: CurrentUser,
    sessions: SessionsDep,
    asset: Annotated[str, Path(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")],
    sensor: Annotated[str | None, Query(max_length=100)] = None,
    since: Annotated[str | None, Query(max_length=40)] = None,
    until: Annotated[str | None, Query(max_length=40)] = None,
    job: Annotated[int | None, Query(ge=1, le=2**31 - 1)] = None,
) -> Response:
    """Verdict timeline, trends against the bands, upload and commissioning forms (and a job's state)."""
    try:
        t0, t1 = _day(since, "since"), _day(until, "until")
        if t1 is not None and until and len(until) == 10:
            t1 = t1 + dt.timedelta(days=1)  # the whole last day
        with sessions() as db:
            a = find_asset(session=db, name=asset, field=None)
            pub = asset_public(session=db, asset=a)
            names = [s.name for s in pub.sensors]
            chosen = sensor if sensor else (names[0] if names else None)
            trends: dict[str, Any] = {}
            features: list[str] = list(BASE_TREND_FEATURES)
            if chosen is not None:
                first = list_trend(session=db, asset=asset, sensor=chosen, feature="0.5x", since=t0, until=t1,
                                   limit=MAX_TREND_LIMIT)
                crack = sorted({str(f["feature"]) for d in recent_upload_findings(db, asset_id=a.id, sensor=chosen)
                                for f in d if isinstance(f, dict) and f.get("rule") == "crack"
                                and isinstance(f.get("feature"), str) and has_trend(f["feature"])})
                features += [f for f in crack if f not in features]
                for feat in features:
                    page = first if feat == "0.5x" else list_trend(session=db, asset=asset, sensor=chosen,
                                                                  feature=feat, since=t0, until=t1,
                                                                  limit=MAX_TREND_LIMIT)
                    trends[feat] = {
                        "unit": feature_unit(feat), "truncated": page.next_cursor is not None,
                        "t": [p.recorded_at.timestamp() for p in page.points],
                        "value": [p.value for p in page.points],
                        "band_min": [p.band.min if p.band else None for p in page.points],
                        "band_max": [p.band.max if p.band else None for p in page.points],
                        "threshold": [p.threshold for p in page.points],
                        "to_threshold": [p.to_threshold for p in page.points],
                        "crank_hz": [p.crank_hz for p in page.points],
                        "verdict": [p.verdict for p in page.points],
                        "recording_id": [p.recording_id for p in page.points],
                    }
            alarms = [alarm_public(session=db, alarm=al) for al in open_alarms(session=db, asset_id=a.id)]
            recent = recent_upload_diagnoses(db, asset_id=a.id, limit=20)
            started = _commission_state(db, job, asset)
            calibration = _calibration(db, a.id, pub.params)
    except ServiceError as exc:
        return _error(user, exc)
    return _html("asset.html", user=user, asset=pub, sensors=names, sensor=chosen, since=since or "",
                 until=until or "", features=features, trends=trends, alarms=alarms, recent=recent,
                 commission_job=started, calibration=calibration,
                 can_write=_RANK[user.role] >= 1)


def _calibration(db: Session, asset_id: int, params: dict[str, Any] | None) -> dict[str, Any] | None:
    """The asset's model calibration as the page shows it, with the minimum detectable faults its sensors'
    active baselines state per speed; None when the asset's model was never calibrated."""
    summary = (params or {}).get("calibration")
    if not isinstance(summary, dict):
        return None
    detectable = []
    for s in sensors_of(session=db, asset_id=asset_id):
        data = baseline_data(session=db, baseline_id=s.active_baseline_id)
        meta = data.get("metadata") if isinstance(data, dict) else None
        rows = meta.get("minimum_detectable") if isinstance(meta, dict) else None
        if isinstance(rows, list) and rows:
            detectable.append({"sensor": s.name, "baseline": s.active_baseline_id, "rows": rows,
                               "baseline_url": f"/ui/baselines/{s.active_baseline_id}"})
    return calibration_view(summary, detectable)


def _commission_state(db: Session, job_id: int | None, asset: str) -> dict[str, Any] | None:
    """A commissioning job of this asset as the page shows it: id, status, baseline, error."""
    if job_id is None:
        return None
    try:
        row = get_job(session=db, job_id=job_id)
    except ServiceError:
        return None
    if row.kind != "baseline-commission" or (row.params or {}).get("asset") != asset:
        return None
    result = row.result or {}
    return {"id": row.id, "status": row.status, "progress": float(row.progress or 0.0),
            "baseline_id": result.get("baseline_id"),
            "activated": result.get("activated"), "refused": result.get("activation_refused"), "error": row.error}


@router.post("/assets/{asset}/commission")
def commission(
    request: Request,
    user: CurrentUser,
    settings: SettingsDep,
    sessions: SessionsDep,
    asset: Annotated[str, Path(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")],
    csrf_token: Annotated[str, Form(max_length=200)] = "",
    sensor: Annotated[str, Form(max_length=100)] = "",
    since: Annotated[str, Form(max_length=40)] = "",
    until: Annotated[str, Form(max_length=40)] = "",
    activate: Annotated[str, Form(max_length=10)] = "",
) -> Response:
    """Start commissioning a baseline from the recordings of a date range (writer, CSRF-checked)."""
    try:
        if not csrf_ok(user.csrf, csrf_token):
            raise Forbidden("the form's CSRF token is missing or wrong")
        _need(user, "writer")
        t0, t1 = _day(since or None, "since"), _day(until or None, "until")
        if t1 is not None and len(until) == 10:
            t1 = t1 + dt.timedelta(days=1)  # the whole last day
        try:
            body = AssetCommission(sensor=sensor, recorded_from=t0, recorded_until=t1, activate=bool(activate))
        except ValidationError as exc:
            first = exc.errors()[0]
            raise InvalidInput(str(first.get("msg", "invalid commissioning request")).removeprefix("Value error, "),
                               field="since") from None
        jobs: JobQueue = request.app.state.jobs
        jobs.check()  # the queue down: refused before anything is written
        with sessions.begin() as db:
            row = submit_commission(session=db, settings=settings, asset=asset, body=body)
    except ServiceError as exc:
        return _error(user, exc)
    jobs.enqueue(row.id, row.kind)
    return RedirectResponse(f"/ui/assets/{asset}?sensor={sensor}&job={row.id}", status_code=303)


@router.post("/assets/{asset}/recordings")
async def upload(
    request: Request,
    user: ScriptUser,
    settings: SettingsDep,
    sessions: SessionsDep,
    store: StoreDep,
    notifier: NotifierDep,
    asset: Annotated[str, Path(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")],
) -> Response:
    """Upload from the browser (writer; CSRF token in ``X-CSRF-Token``): JSON ``{id, url}`` of the report.

    Errors answer with the API's RFC 9457 problem bodies.
    """
    try:
        if not csrf_ok(user.csrf, request.headers.get("x-csrf-token")):
            raise Forbidden("the upload's CSRF token is missing or wrong")
        _need(user, "writer")
        form_data = await parse_upload(request, store=store, max_bytes=settings.max_upload_bytes)
        try:
            fields = {k: v for k, v in form_data.fields.items() if k != "csrf_token"}
            fields["asset"] = asset
            if fields.get("recorded_at") and len(fields["recorded_at"]) == 16:  # <input type=datetime-local>, UTC
                fields["recorded_at"] += ":00+00:00"
            form = parse_form(fields, recorded_at_skew_s=settings.recorded_at_skew_s)
            if form_data.file is None:
                raise InvalidInput("choose a trace file", field="file")
        except BaseException:
            if form_data.file is not None:
                form_data.file.discard()
            raise
        done = await run_in_threadpool(
            ingest, sessions=sessions, store=store, pending=form_data.file, form=form,
            filename=form_data.filename,
            analyser=upload_analyser(settings),
            alarm_clear_after=settings.alarm_clear_after, webhook_urls=tuple(settings.webhook_url_list),
            alarm_on_caveated=settings.alarm_on_caveated)
    except ServiceError as exc:
        return problem_for(exc)
    except Exception as exc:  # library domain errors (unreadable trace…) answer as in the API
        if transient_error(exc):  # the database away: 503 with Retry-After, as in the API
            return problem_for(unavailable())
        code = getattr(exc, "code", None)
        if code is None or isinstance(exc, DatabaseError):  # SQLAlchemy's own error codes are no problem codes
            raise
        return problem_response(library_status(str(code)), str(code), str(exc), field="file")
    notifier.dispatch(done.deliveries)
    rid = done.recording.id
    return JSONResponse({"id": rid, "url": f"/ui/recordings/{rid}", "created": done.created},
                        status_code=201 if done.created else 200)


# --- baseline ------------------------------------------------------------------------------------------


def _feature_order(name: str) -> tuple[int, float, str]:
    """Crank orders first (0.5x…), then driven-shaft harmonics (1fd…), then the indices."""
    for rank, suffix in ((0, "x"), (1, "fd")):
        head = name[: -len(suffix)]
        if name.endswith(suffix) and head.replace(".", "", 1).isdigit():
            return rank, float(head), name
    return 2, 0.0, name


@router.get("/baselines/{baseline_id}", response_class=HTMLResponse)
def baseline_page(user: CurrentUser, sessions: SessionsDep, settings: SettingsDep,
                  baseline_id: Annotated[int, Path(ge=1, le=2**31 - 1)]) -> Response:
    """A few plots of a feature's band and alarm threshold against crank speed, each with a feature selector."""
    try:
        with sessions() as db:
            row = get_baseline(session=db, baseline_id=baseline_id)
            summary = baseline_summary(session=db, row=row)
            data = dict(row.data)
    except ServiceError as exc:
        return _error(user, exc)
    grid = sorted(data.get("grid") or [], key=lambda g: g.get("crank_hz", 0.0))
    names: list[str] = []
    for g in grid:
        names += [n for n in (g.get("bands") or {}) if n not in names]
    names.sort(key=_feature_order)
    commissioned = isinstance((data.get("metadata") or {}).get("tolerance"), dict)
    judged = analysis.band_thresholds(grid, rules=settings.rules, tolerance_intervals=commissioned)
    bands = {}
    for n in names:
        pts = [(g["crank_hz"], (g.get("bands") or {}).get(n)) for g in grid]
        bands[n] = {"unit": feature_unit(n), "speed_hz": [p[0] for p in pts],
                    "min": [None if b is None else b.get("min") for _, b in pts],
                    "mean": [None if b is None else b.get("mean") for _, b in pts],
                    "max": [None if b is None else b.get("max") for _, b in pts],
                    "count": [None if b is None else b.get("count") for _, b in pts],
                    "threshold": judged[n]["threshold"] if n in judged else None,
                    "direction": judged[n]["direction"] if n in judged else None,
                    "rule": judged[n]["rule"] if n in judged else None}
    raw_meta = data.get("metadata")
    meta: dict[str, Any] = raw_meta if isinstance(raw_meta, dict) else {}
    # the first plots show the judged features (the rules' order), the selector every feature
    shown = [n for n in judged if n in bands][:3]
    shown += [n for n in names if n not in shown][: max(0, 3 - len(shown))]
    return _html("baseline.html", user=user, baseline=summary, grid=grid, bands=bands, features=names,
                 shown=shown, judged=[n for n in judged if n in bands], rules=settings.rules,
                 tolerance=meta.get("tolerance"), commissioning=meta.get("commissioning"),
                 detectable=stated_sentences(meta), signatures_from=meta.get("signatures_from"))


@router.get("", include_in_schema=False)
def ui_root() -> RedirectResponse:
    """``/ui`` → ``/ui/``."""
    return RedirectResponse("/ui/", status_code=307)
