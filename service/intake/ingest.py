"""The upload path: ingest an uploaded trace (store, extract, diagnose) in one transaction.

:func:`ingest` is the whole upload path after the body has streamed in: resolve
asset and sensor, return the existing recording if these bytes were uploaded for
this sensor before, analyse the trace against the sensor's active baseline, then
— under the store's lock — put the file in place and commit the recording and
its diagnosis in one transaction. Any failure before the commit leaves the
database and the store as they were. It joins the store and the pipeline, so it
lives above both.

A recording is identified by its bytes *and* how they are read (channel, sample
rate, format: :func:`~service.store.recordings.read_key`). Re-uploading it answers
with the stored recording and, when the upload carried another ``recorded_at``
or note, a ``notice`` saying that the stored one was kept. Errors of the analysis
never name the server's files: the temporary upload is called by the client's
file name.

Database faults (:func:`service.store.db.transient_error`): the reads before the
analysis are retried once; a connection lost around the commit is resolved by asking
again whether the recording is stored — yes: 201 (with the view read inside the
transaction, as every 201), no: the transaction runs once more, then 503
with the placed file removed; cannot tell: 503 :class:`~service.errors.OutcomeUnknown`
with the file kept for the orphan sweep. The same bytes sent again answer the stored
recording, so a client's retry never makes a duplicate. The analysis itself is admitted
against the process's memory budget (:mod:`service.intake.admission`).
"""

from __future__ import annotations

import datetime as dt
import functools
import logging
import re
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError
from sqlalchemy.exc import DBAPIError, IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from diagnostics import DiagnosticsError
from service.config import Settings
from service.errors import InvalidInput, OutcomeUnknown, ServiceError, ServiceUnavailable
from service.intake.admission import analysis_gate, gated
from service.pipeline import analysis
from service.schemas import RecordingForm, RecordingPublic
from service.store.alarms import update_alarms
from service.store.assets import AssetRow, SensorRow, asset_sensor, find_asset, find_sensor
from service.store.baselines import baseline_data
from service.store.db import retry_transient, transient_error, unavailable
from service.store.diagnoses import add_diagnosis
from service.store.recordings import (
    RecordingRow,
    add_recording,
    find_by_hash,
    find_by_names,
    read_key,
    recording_public,
    recording_view,
)
from service.store.traces import PendingTrace, TraceStore
from service.store.trends import add_feature_rows
from service.store.webhooks import record_deliveries

__all__ = [
    "Analyser",
    "Ingested",
    "answer_from_store",
    "ingest",
    "parse_form",
    "scrub_paths",
    "stored_answer",
    "upload_analyser",
]

log = logging.getLogger(__name__)

#: Attempts to learn whether an upload's commit went through after its connection was lost.
COMMIT_CHECKS = 10

#: The analysis an upload runs: :func:`service.pipeline.analysis.analyse_trace` or a stand-in.
Analyser = Callable[..., analysis.AnalysisResult]


def upload_analyser(settings: Settings) -> Analyser:
    """The analysis of an upload under ``settings``: their rule set and decoded-size bound, admitted
    against this process's memory budget (:mod:`service.intake.admission`)."""
    return gated(functools.partial(analysis.analyse_trace, rules=settings.rules,
                                   max_decoded_bytes=settings.decoded_limit_bytes), analysis_gate(settings))


@dataclass(frozen=True)
class Ingested:
    """Result of an upload: the recording view, whether it was new, webhook deliveries to send."""

    recording: RecordingPublic
    created: bool
    deliveries: tuple[int, ...] = ()


#: Which request field a library error of the reading step is about.
_ERROR_FIELDS = {
    "missing-sample-rate": "sample_rate_hz",
    "sample-rate-conflict": "sample_rate_hz",
    "unknown-channel": "channel",
    "cycle-reference-outside-record": "cycle_reference_s",
}
_UPLOAD_TMP = re.compile(r"\S*upload-[A-Za-z0-9_]+\.part")


def scrub_paths(message: str, path: Path, label: str) -> str:
    """``message`` with the file ``path`` (full, or its name) replaced by ``label``."""
    for text in (str(path), path.name):
        message = message.replace(text, label)
    return _UPLOAD_TMP.sub(label, message)


@contextmanager
def _client_facing(path: Path, filename: str) -> Iterator[None]:
    """Errors raised inside name the client's file, never the server's path."""
    label = repr(filename) if filename else "the uploaded file"
    try:
        yield
    except (DiagnosticsError, ServiceError, ValueError) as exc:
        if isinstance(exc, ServiceError):
            exc.detail = scrub_paths(exc.detail, path, label)
        exc.args = tuple(scrub_paths(a, path, label) if isinstance(a, str) else a for a in exc.args)
        code = getattr(exc, "code", None)
        if getattr(exc, "field", None) is None and code in _ERROR_FIELDS:
            exc.field = _ERROR_FIELDS[code]  # type: ignore[union-attr]
        raise


def _notice(existing: RecordingRow, form: RecordingForm) -> str | None:
    """What of this upload was not kept because the same recording exists."""
    parts = []
    if form.recorded_at is not None and form.recorded_at != existing.recorded_at:
        parts.append(
            f"recorded_at {form.recorded_at.isoformat()} was not kept: the stored recording "
            f"says {existing.recorded_at.isoformat()}"
        )
    if form.note and form.note != existing.note:
        parts.append("the note was not kept: the stored recording has its own")
    if not parts:
        return None
    return (
        f"these bytes, read the same way, were uploaded before as recording {existing.id}; "
        + "; ".join(parts)
    )


def parse_form(fields: dict[str, str], *, recorded_at_skew_s: float) -> RecordingForm:
    """Validate the upload's text fields (empty strings count as absent): the one check of every way in.

    The API and the web page both call it, so a value one refuses the other refuses too:
    the schema's types and bounds, and ``recorded_at`` no later than the server's clock plus
    ``recorded_at_skew_s`` (s, setting ``IASMON_RECORDED_AT_SKEW_S``).
    """
    data: dict[str, Any] = {k: v for k, v in fields.items() if v != ""}
    try:
        form = RecordingForm.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err.get("loc", ())) or None
        raise InvalidInput(f"{field or 'form'}: {err.get('msg', 'invalid')}", field=field) from exc
    latest = dt.datetime.now(dt.UTC) + dt.timedelta(seconds=recorded_at_skew_s)
    if form.recorded_at is not None and form.recorded_at > latest:
        raise InvalidInput(
            f"recorded_at {form.recorded_at.isoformat()} is in the future (the server's "
            f"clock allows up to {recorded_at_skew_s:g} s ahead)",
            field="recorded_at",
        )
    return form


def _read_options(form: RecordingForm, filename: str) -> analysis.ReadOptions:
    """How the upload's bytes are to be read: its form's reader fields and the client's file name."""
    return {
        "filename": filename or None,
        "sample_rate_hz": form.sample_rate_hz,
        "channel": form.channel,
        "format": form.format,
        "scale_v": form.scale_v,
        "cycle_reference_s": form.cycle_reference_s,
    }


def _stored(session: Session, form: RecordingForm, digest: str,
            key: str) -> tuple[AssetRow, SensorRow, RecordingRow | None]:
    """The upload's asset and sensor (404 when unknown) and the recording of these bytes read this way."""
    asset = find_asset(session=session, name=form.asset)
    sensor = find_sensor(session=session, asset=asset, name=form.sensor)
    return asset, sensor, find_by_hash(session=session, sensor_id=sensor.id, sha256=digest, read_key=key)


def answer_from_store(
    *, sessions: sessionmaker[Session], digest: str, form: RecordingForm, filename: str
) -> Ingested | None:
    """The answer :func:`ingest` gives for bytes of SHA-256 ``digest`` (hex) already stored, before they
    arrive: the stored recording (``created`` false, with its ``notice``) if these bytes read this way
    were uploaded for this sensor before, else None (the bytes must be read and ingested).

    The same lookup as :func:`ingest`'s, so a client that declares its digest gets the answer that
    sending the bytes would give; unknown asset or sensor raise the same 404.
    """

    def look_up() -> Ingested | None:
        with sessions() as session:
            return stored_answer(session, digest=digest, form=form, filename=filename)

    return retry_transient(look_up)


def stored_answer(session: Session, *, digest: str, form: RecordingForm, filename: str) -> Ingested | None:
    """:func:`answer_from_store`'s look-up in ``session`` (a caller's that has other reads to make in it)."""
    key = read_key(_read_options(form, filename))
    # A file held already (the re-send this path is for) in one query, with its upload judgement; only
    # a miss asks which of asset, sensor and recording is unknown. ``found`` and ``rows`` keep the asset
    # and sensor referenced while the view is built: the session's identity map holds them weakly, and
    # the view reads them there.
    found = find_by_names(session=session, asset_name=form.asset, sensor_name=form.sensor, sha256=digest,
                          read_key=key)
    if found is not None:
        return _held(found[2], form, recording_view(session=session, recording=found[2], diagnosis=found[3]))
    rows = _stored(session, form, digest, key)
    existing = rows[2]
    return None if existing is None else _existing(session, existing, form)


# Over 80 lines on purpose: one upload's steps share the pending trace, discarded on any failure until the one
# commit.
def ingest(
    *,
    sessions: sessionmaker[Session],
    store: TraceStore,
    pending: PendingTrace,
    form: RecordingForm,
    filename: str,
    analyser: Analyser | None = None,
    alarm_clear_after: int = 3,
    webhook_urls: tuple[str, ...] = (),
    alarm_on_caveated: bool = False,
) -> Ingested:
    """Store, extract and diagnose one uploaded trace; see the module docstring.

    Parameters
    ----------
    sessions : sessionmaker
        Session factory of the service database.
    store : TraceStore
        The raw trace store.
    pending : PendingTrace
        The streamed-in upload; consumed (placed or discarded) in every case.
    form : RecordingForm
        The validated text fields.
    filename : str
        The client's file name (a format hint and a label, never a path).
    analyser : callable
        The analysis function; default :func:`service.pipeline.analysis.analyse_trace`.
    alarm_clear_after : int
        Consecutive normal verdicts that clear an alarm (:func:`service.store.alarms.update_alarms`).
    webhook_urls : tuple of str
        Webhook URLs; a delivery row per alarm event and URL is committed with the diagnosis.
    alarm_on_caveated : bool
        Whether a caveated verdict (an unsteady record's) opens and clears alarms
        (``IASMON_ALARM_ON_CAVEATED``; default it changes none).
    """
    try:
        digest = pending.finish()
        if pending.size_bytes == 0:
            raise InvalidInput("the uploaded file is empty", field="file")

        opts = _read_options(form, filename)
        key = read_key(opts)

        def look_up() -> tuple[int, int, analysis.SensorSpec, list[Any], int | None, Any] | Ingested:
            with sessions() as session:
                # the asset with all its sensors in one query (404 as _stored's when unknown)
                asset, sensor, sensors = asset_sensor(session=session, asset_name=form.asset, sensor_name=form.sensor)
                existing = find_by_hash(session=session, sensor_id=sensor.id, sha256=digest, read_key=key)
                # These bytes read this way before: the stored recording answers, nothing else is read.
                if existing is not None:
                    return _existing(session, existing, form)
                spec = analysis.sensor_spec(sensor, asset)
                # the asset's other sensors: a trace sent as the wrong one is told by its pulse rate
                others = [analysis.sensor_reading(s.name, s.pulses_per_rev, s.crank_ratio, s.preset)
                          for s in sensors if s.id != sensor.id]
                baseline_id = sensor.active_baseline_id
                baseline = baseline_data(session=session, baseline_id=baseline_id)
                return asset.id, sensor.id, spec, others, baseline_id, baseline

        found = retry_transient(look_up)
        if isinstance(found, Ingested):
            pending.discard()
            return found
        asset_id, sensor_id, spec, others, baseline_id, baseline = found
        analyse = analyser or analysis.analyse_trace
        path = pending.to_file()  # new bytes: written now, for the analysis to read and the store to keep
        with _client_facing(path, filename):
            result = analyse(path, spec=spec, baseline=baseline, others=others, **opts)
    except BaseException:
        pending.discard()
        raise

    now = dt.datetime.now(dt.UTC)
    recorded_at = form.recorded_at.astimezone(dt.UTC) if form.recorded_at else now
    extraction = {**result.extraction, "read_options": opts}

    #: The view of the recording as the last attempt wrote it, read inside its transaction: the
    #: answer once the commit went through.
    written: dict[int, RecordingPublic] = {}

    def commit() -> tuple[int, list[int]]:
        with sessions.begin() as session:
            rec = add_recording(
                session=session,
                asset_id=asset_id,
                sensor_id=sensor_id,
                sha256=digest,
                read_key=key,
                size_bytes=pending.size_bytes,
                filename=filename[:255],
                format=result.format,
                sample_rate_hz=result.sample_rate_hz,
                channel=result.channel,
                recorded_at=recorded_at,
                uploaded_at=now,
                note=form.note,
                extraction=extraction,
            )
            rec_id = rec.id
            diagnosis = add_diagnosis(session, result, recording_id=rec_id, asset_id=asset_id, sensor_id=sensor_id,
                                      baseline_id=baseline_id if baseline is not None else None,
                                      recorded_at=recorded_at, created_at=now)
            add_feature_rows(session=session, diagnosis=diagnosis,
                             components=result.extraction.get("components") or {})
            events = update_alarms(session=session, asset_id=asset_id, sensor_id=sensor_id, recording_id=rec_id,
                                   verdict=result.verdict, clear_after=alarm_clear_after,
                                   caveated=bool(result.diagnosis.get("caveats")),
                                   alarm_on_caveated=alarm_on_caveated)
            deliveries = record_deliveries(session=session, events=events, urls=webhook_urls)
            session.flush()
            written.clear()
            written[rec_id] = recording_public(session=session, recording=rec)
            return rec_id, deliveries

    def stored() -> RecordingRow | None:
        with sessions() as session:
            return find_by_hash(session=session, sensor_id=sensor_id, sha256=digest, read_key=key)

    try:
        with store.placed(pending):
            for attempt in (1, 2):
                try:
                    rec_id, deliveries = commit()
                    break
                except DBAPIError as exc:
                    if not transient_error(exc):
                        raise
                    # The connection was lost: before or after the COMMIT reached the server? Ask again.
                    try:
                        other = retry_transient(stored, attempts=COMMIT_CHECKS, delay_s=0.2)
                    except ServiceUnavailable as away:
                        # Cannot tell: the file stays (see OutcomeUnknown); a retry of the same
                        # bytes answers the stored recording if the commit did happen.
                        raise OutcomeUnknown(
                            "the database connection was lost while storing the upload and its outcome "
                            "cannot be read; send the same upload again (it is not stored twice)",
                            retry_after_s=away.retry_after_s,
                        ) from exc
                    if other is not None and other.id in written:  # our commit went through
                        log.warning("upload of %s: the commit went through before the connection was lost",
                                    digest[:12])
                        rec_id, deliveries = other.id, []  # the webhook sweep sends its deliveries
                        break
                    if other is not None:  # the same bytes committed concurrently
                        raise IntegrityError("a concurrent upload of the same bytes", None, exc) from exc
                    if attempt == 2:
                        raise unavailable("the database connection was lost twice while storing the upload") \
                            from exc
                    log.warning("upload of %s: the connection was lost before the commit; storing again",
                                digest[:12])
    except IntegrityError as refused:
        # The same bytes for the same sensor committed concurrently: answer with that one.
        def concurrent() -> Ingested | None:
            with sessions() as session:
                other = find_by_hash(session=session, sensor_id=sensor_id, sha256=digest, read_key=key)
                return None if other is None else _existing(session, other, form)

        if (existing := retry_transient(concurrent)) is None:
            raise refused  # not a duplicate: another constraint refused the row
        return existing

    # Committed: the answer is the view read inside the transaction, after its last write — what reading
    # it back now would give (the upload's diagnosis is its own, re-analyses add others), so the 201 needs
    # no more of the database and is given even if the database cannot be read now.
    return Ingested(written[rec_id], True, tuple(deliveries))


def _existing(session: Session, existing: RecordingRow, form: RecordingForm) -> Ingested:
    return _held(existing, form, recording_public(session=session, recording=existing))


def _held(existing: RecordingRow, form: RecordingForm, view: RecordingPublic) -> Ingested:
    """The answer of an upload of bytes stored already as ``existing``, whose view is ``view``."""
    return Ingested(view.model_copy(update={"notice": _notice(existing, form)}), False)
