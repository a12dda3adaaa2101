"""Webhook notifications of alarm events: signed JSON POSTs, retried with backoff, recorded.

:func:`record_deliveries` adds one ``webhook_deliveries`` row (``pending``) per
event and URL inside the transaction that caused the event, so a notification is
never lost by a crash between the commit and the send. :class:`Notifier` sends
them from one background thread: ``POST`` of the row's JSON payload with

- ``Content-Type: application/json``
- ``X-Iasmon-Event``: ``opened``, ``acknowledged`` or ``cleared``
- ``X-Iasmon-Delivery``: the delivery id (receivers can drop duplicates)
- ``X-Iasmon-Signature``: ``sha256=`` + hex HMAC-SHA256 of the exact body bytes
  under ``IASMON_WEBHOOK_SECRET``

A 2xx answer marks the row ``delivered``; anything else (other status, refused
connection, time-out) is retried after 0.5, 1, 2, … s (doubling) up to
:data:`MAX_ATTEMPTS` attempts, then the row is ``failed``. Every attempt updates
``attempts``, ``last_status_code`` and ``last_error``.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import hmac
import json
import logging
import queue
import threading
import urllib.error
import urllib.request
from collections.abc import Sequence
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from service.store.alarms import AlarmEvent, alarm_public
from service.store.models import Alarm, WebhookDelivery, utcnow

__all__ = ["MAX_ATTEMPTS", "RESEND_AFTER_S", "Notifier", "record_deliveries", "sign", "stale_deliveries"]

log = logging.getLogger(__name__)

MAX_ATTEMPTS = 5
FIRST_BACKOFF_S = 0.5
TIMEOUT_S = 5.0
#: A delivery still ``pending`` this long after it was recorded, s, was left by a process that
#: died before sending it (a live one ends its attempts within ~35 s): the job workers' sweep
#: sends it (at least once: receivers drop duplicates by ``X-Iasmon-Delivery``).
RESEND_AFTER_S = 120.0


def sign(secret: str, body: bytes) -> str:
    """The ``X-Iasmon-Signature`` value of ``body``: ``sha256=<hex HMAC-SHA256>``.

    Examples
    --------
    >>> sign("key", b"{}")[:7]
    'sha256='
    """
    return "sha256=" + hmac.new(secret.encode(), body, hashlib.sha256).hexdigest()


def record_deliveries(*, session: Session, events: Sequence[AlarmEvent], urls: Sequence[str]) -> list[int]:
    """Add a pending delivery per event and URL (inside the caller's transaction); their ids."""
    ids: list[int] = []
    if not urls:
        return ids
    for ev in events:
        alarm = session.get(Alarm, ev.alarm_id)
        assert alarm is not None
        session.flush()
        payload = {"event": ev.event, "alarm": alarm_public(session=session, alarm=alarm).model_dump(mode="json")}
        for url in urls:
            row = WebhookDelivery(alarm_id=alarm.id, event=ev.event, url=url, payload=payload, status="pending",
                                  attempts=0, created_at=utcnow())
            session.add(row)
            session.flush()
            ids.append(row.id)
    return ids


def stale_deliveries(*, session: Session, older_than_s: float = RESEND_AFTER_S, limit: int = 500) -> list[int]:
    """Ids of the deliveries still ``pending`` ``older_than_s`` after they were recorded (oldest first)."""
    cutoff = utcnow() - dt.timedelta(seconds=older_than_s)
    return list(session.scalars(
        select(WebhookDelivery.id)
        .where(WebhookDelivery.status == "pending", WebhookDelivery.created_at < cutoff)
        .order_by(WebhookDelivery.id)
        .limit(limit)
    ))


class Notifier:
    """Sends recorded deliveries from one background thread (see the module docstring).

    Parameters
    ----------
    sessions : sessionmaker
        Session factory of the service database.
    secret : str
        HMAC key of the signature.
    first_backoff_s : float
        Wait before the first retry, s; doubled after each failed attempt.
    """

    def __init__(self, sessions: sessionmaker[Session], secret: str, *,
                 first_backoff_s: float = FIRST_BACKOFF_S) -> None:
        self._sessions = sessions
        self._secret = secret
        self._backoff = first_backoff_s
        self._queue: queue.Queue[int | None] = queue.Queue()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()

    def dispatch(self, delivery_ids: Sequence[int]) -> None:
        """Queue deliveries for sending (starts the thread on first use)."""
        if not delivery_ids:
            return
        with self._lock:
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="iasmon-webhooks", daemon=True)
                self._thread.start()
        for i in delivery_ids:
            self._queue.put(i)

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop the thread (pending rows stay ``pending`` in the database)."""
        self._stop.set()
        self._queue.put(None)
        if self._thread is not None:
            self._thread.join(timeout_s)

    def _run(self) -> None:
        while not self._stop.is_set():
            item = self._queue.get()
            if item is None:
                return
            try:
                self._deliver(item)
            except Exception:  # the thread must outlive one bad row
                log.exception("webhook delivery %d failed unexpectedly", item)

    def _attempt(self, url: str, body: bytes, headers: dict[str, str]) -> tuple[int | None, str | None]:
        req = urllib.request.Request(url, data=body, headers=headers, method="POST")
        try:
            with urllib.request.urlopen(req, timeout=TIMEOUT_S) as resp:
                return int(resp.status), None
        except urllib.error.HTTPError as exc:
            return int(exc.code), f"HTTP {exc.code}"
        except (urllib.error.URLError, OSError, ValueError) as exc:
            return None, str(getattr(exc, "reason", exc))

    def _deliver(self, delivery_id: int) -> None:
        with self._sessions() as session:
            row = session.get(WebhookDelivery, delivery_id)
            if row is None or row.status != "pending":
                return
            url, payload, event = row.url, row.payload, row.event
        body = json.dumps(payload, separators=(",", ":"), sort_keys=True).encode()
        headers = {"Content-Type": "application/json", "User-Agent": "iasmon-webhook",
                   "X-Iasmon-Event": event, "X-Iasmon-Delivery": str(delivery_id),
                   "X-Iasmon-Signature": sign(self._secret, body)}
        wait = self._backoff
        for attempt in range(1, MAX_ATTEMPTS + 1):
            code, error = self._attempt(url, body, headers)
            ok = code is not None and 200 <= code < 300
            self._record(delivery_id, attempt, code, error, ok, final=ok or attempt == MAX_ATTEMPTS)
            if ok:
                return
            if attempt < MAX_ATTEMPTS and self._stop.wait(wait):
                return
            wait *= 2

    def _record(self, delivery_id: int, attempt: int, code: int | None, error: str | None, ok: bool,
                *, final: bool) -> None:
        values: dict[str, Any] = {"attempts": attempt, "last_status_code": code, "last_error": error}
        if ok:
            values.update(status="delivered", delivered_at=utcnow())
        elif final:
            values["status"] = "failed"
        with self._sessions.begin() as session:
            row = session.get(WebhookDelivery, delivery_id)
            if row is not None:
                for k, v in values.items():
                    setattr(row, k, v)
        if final and not ok:
            log.warning("webhook delivery %d failed after %d attempts: %s", delivery_id, attempt, error)
