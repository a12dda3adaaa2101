"""Webhook notifications of alarm events: signed JSON POSTs, retried with backoff, recorded.

:func:`service.store.webhooks.record_deliveries` adds one ``webhook_deliveries`` row (``pending``) per
event and URL inside the transaction that caused the event, so a notification is
never lost by a crash between the commit and the send. :class:`Notifier` sends
them from one background thread per URL (a slow or dead receiver delays only its own
deliveries; each URL's events go out in the order they happened): ``POST`` of the row's
JSON payload with

- ``Content-Type: application/json``
- ``X-Iasmon-Event``: ``opened``, ``acknowledged`` or ``cleared``
- ``X-Iasmon-Delivery``: the delivery id (receivers can drop duplicates)
- ``X-Iasmon-Signature``: ``sha256=`` + hex HMAC-SHA256 of the exact body bytes
  under ``IASMON_WEBHOOK_SECRET``

A 2xx answer marks the row ``delivered``. A redirect (3xx) is never followed (it would
carry the signed body, or drop it, to an address nobody configured): the row is ``failed``
at once with the 3xx code. Anything else (other status, refused connection, an answer
slower than ``IASMON_WEBHOOK_TIMEOUT_S``) is retried after 0.5, 1, 2, … s (doubling) up to
:data:`MAX_ATTEMPTS` attempts, then the row is ``failed``. Every attempt updates
``attempts``, ``last_status_code`` and ``last_error``; admins read them at
``GET /api/v1/webhooks/deliveries``.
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
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from service.store.webhooks import delivery_urls, pending_delivery, record_attempt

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


class _NoRedirects(urllib.request.HTTPRedirectHandler):
    """Refuse every redirect: urllib then raises the 3xx answer as an ``HTTPError``."""

    def redirect_request(self, req: Any, fp: Any, code: int, msg: str, headers: Any, newurl: str) -> None:
        return None


_OPENER = urllib.request.build_opener(_NoRedirects)


class Notifier:
    """Sends recorded deliveries, one background thread per URL (see the module docstring).

    Parameters
    ----------
    sessions : sessionmaker
        Session factory of the service database.
    secret : str
        HMAC key of the signature.
    first_backoff_s : float
        Wait before the first retry, s; doubled after each failed attempt.
    timeout_s : float
        Time one attempt may take (connect and answer), s.
    """

    def __init__(self, sessions: sessionmaker[Session], secret: str, *,
                 first_backoff_s: float = FIRST_BACKOFF_S, timeout_s: float = TIMEOUT_S) -> None:
        self._sessions = sessions
        self._secret = secret
        self._backoff = first_backoff_s
        self._timeout_s = timeout_s
        self._queues: dict[str, queue.Queue[int | None]] = {}
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()

    def dispatch(self, delivery_ids: Sequence[int]) -> None:
        """Queue deliveries for sending, each on its URL's sender (started on first use)."""
        if not delivery_ids:
            return
        with self._sessions() as session:
            urls = delivery_urls(session=session, delivery_ids=list(delivery_ids))
        for i in delivery_ids:
            url = urls.get(i)
            if url is not None:
                self._sender(url).put(i)

    def _sender(self, url: str) -> queue.Queue[int | None]:
        with self._lock:
            q = self._queues.get(url)
            if q is None:
                q = self._queues[url] = queue.Queue()
                t = threading.Thread(target=self._run, args=(q,), name=f"iasmon-webhook-{len(self._queues)}",
                                     daemon=True)
                self._threads.append(t)
                t.start()
            return q

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop the senders (pending rows stay ``pending`` in the database)."""
        self._stop.set()
        with self._lock:
            queues, threads = list(self._queues.values()), list(self._threads)
        for q in queues:
            q.put(None)
        for t in threads:
            t.join(timeout_s)

    def _run(self, q: queue.Queue[int | None]) -> None:
        while not self._stop.is_set():
            item = q.get()
            if item is None:
                return
            try:
                self._deliver(item)
            except Exception:  # the thread must outlive one bad row
                log.exception("webhook delivery %d failed unexpectedly", item)

    def _attempt(self, url: str, body: bytes, headers: dict[str, str]) -> tuple[int | None, str | None]:
        req = urllib.request.Request(url, data=body, headers=headers, method="POST")
        try:
            with _OPENER.open(req, timeout=self._timeout_s) as resp:
                return int(resp.status), None
        except urllib.error.HTTPError as exc:
            if 300 <= exc.code < 400:
                where = exc.headers.get("Location", "") if exc.headers is not None else ""
                return int(exc.code), f"HTTP {exc.code}: redirect to {where[:200]!r} not followed"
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
            redirected = code is not None and 300 <= code < 400  # the same answer again: no retry
            self._record(delivery_id, attempt, code, error, ok, final=ok or redirected or attempt == MAX_ATTEMPTS)
            if ok or redirected:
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
