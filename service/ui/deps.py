"""Dependencies of the web pages: the app's state and the signed-in person.

``CurrentUser`` is the person signed in with a valid session cookie whose session is
still open on the server and whose key is still active; a page reached without one
answers with a redirect to the sign-in page (:func:`install_sign_in`), a script's request (the upload) with a 401
problem body. ``SettingsDep``, ``SessionsDep``, ``StoreDep`` and ``NotifierDep``
(:mod:`service.intake.state`, shared with the API) are the app's settings, session
factory, trace store and webhook notifier.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, FastAPI, Request
from fastapi.responses import RedirectResponse, Response

from service.config import SESSION_COOKIE
from service.errors import Unauthorized
from service.intake.state import NotifierDep, SessionsDep, SettingsDep, StoreDep, get_sessions, get_settings
from service.store.sessions import session_is_open
from service.ui.session import UiSession, read_token

__all__ = [
    "CurrentUser",
    "NotifierDep",
    "ScriptUser",
    "SessionsDep",
    "SettingsDep",
    "SignInRequired",
    "StoreDep",
    "install_sign_in",
    "signed_in",
]


class SignInRequired(Exception):
    """A page was asked for without a valid session: the answer is the sign-in page."""


def signed_in(request: Request) -> UiSession | None:
    """The signed-in session, if the cookie is valid, its server-side session open (not signed out,
    not expired) and its key still active with the same role."""
    s = read_token(get_settings(request).session_secret, request.cookies.get(SESSION_COOKIE))
    if s is None:
        return None
    with get_sessions(request)() as db:
        if not session_is_open(session=db, sid=s.sid, key_id=s.key_id, role=s.role):
            return None
    return s


def current_user(request: Request) -> UiSession:
    """The signed-in person of a page; :class:`SignInRequired` without one."""
    user = signed_in(request)
    if user is None:
        raise SignInRequired
    return user


def script_user(request: Request) -> UiSession:
    """The signed-in person of a page script's request; 401 (a problem body) without one."""
    user = signed_in(request)
    if user is None:
        raise Unauthorized("sign in first")
    return user


CurrentUser = Annotated[UiSession, Depends(current_user)]
ScriptUser = Annotated[UiSession, Depends(script_user)]


async def _to_sign_in(request: Request, exc: Exception) -> Response:
    return RedirectResponse("/ui/login", status_code=303)


def install_sign_in(app: FastAPI) -> None:
    """Answer a page asked for without a session with a redirect to the sign-in page."""
    app.add_exception_handler(SignInRequired, _to_sign_in)
