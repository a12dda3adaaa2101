"""The engineer's web view: sign-in, fleet, recording report, asset history, baselines.

``pages`` holds the ``/ui`` routes, ``setup`` those of setup (assets, baselines, jobs, the alarm
history), ``deps`` their dependencies (the app's state and
``CurrentUser``, the signed-in person), ``session`` the signed session cookie and the
CSRF tokens, ``render`` the Jinja2 templates and the self-contained report file;
``templates/`` and ``static/`` (the page script, styles and the vendored uPlot
build, refreshed by ``scripts/vendor_uplot.sh``) are package data served by the
service itself — no CDN, no Node at run time. It is a sibling of :mod:`service.api`
and never imports it: uploads go through :mod:`service.intake`, errors of the page
script's requests are the same RFC 9457 bodies (:mod:`service.intake.problems`).
:mod:`service.app` mounts both.
"""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

from service.ui.render import STATIC_DIR

__all__ = ["install_ui"]


def install_ui(app: FastAPI) -> None:
    """Add the ``/ui`` pages, their static files and the sign-in redirect to ``app``."""
    from service.ui.deps import install_sign_in
    from service.ui.pages import router
    from service.ui.setup import router as setup_router

    install_sign_in(app)
    app.include_router(setup_router)  # before the pages' /ui/assets/{asset}: /ui/new-asset and the rest
    app.include_router(router)
    app.mount("/ui/static", StaticFiles(directory=str(STATIC_DIR)), name="ui-static")
