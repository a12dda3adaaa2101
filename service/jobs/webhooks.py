"""Webhook notifications of alarm events: signed JSON POSTs, retried with backoff, recorded.

:func:`service.store.webhooks.record_deliveries` adds one ``webhook_deliveries`` row (``pending``) per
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

import hashlib
import hmac
import json
import logging
import queue
import threading
import urllib.error
import urllib.request
from collections.abc import Sequence

from sqlalchemy.orm import Session, sessionmaker

from service.store.webhooks import pending_delivery, record_attempt

__all__ = ["MAX_ATTEMPTS", "Notifier", "sign"]

log = logging.getLogger(__name__)

MAX_ATTEMPTS = 5
FIRST_BACKOFF_S = 0.5
TIMEOUT_S = 5.0


def sign(secret: str, body: bytes) -> str:
    """The ``X-Iasmon-Signature`` value of ``body``: ``sha256=<hex HMAC-SHA256>``.

    Examples
    --------
    >>> sign("key", b"{}")[:7]
    'sha256='
    """
    return "sha256=" + hmac.new(secret.encode(), body, hashlib.sha256).hexdigest()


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
            pending = pending_delivery(session=session, delivery_id=delivery_id)
        if pending is None:
            return
        url, payload, event = pending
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
        with self._sessions.begin() as session:
            record_attempt(session=session, delivery_id=delivery_id, attempt=attempt, code=code, error=error,
                           ok=ok, final=final)
        if final and not ok:
            log.warning("webhook delivery %d failed after %d attempts: %s", delivery_id, attempt, error)
