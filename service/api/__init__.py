"""The HTTP face of the service: the FastAPI application and its routes.

``app`` builds the application and starts what it holds (database, trace store,
job queue and embedded worker), ``deps`` the ``Annotated`` dependencies (sessions, settings, API-key
guards), ``main`` and ``routes/`` one router per resource under ``/api/v1``,
``problems`` the one handler turning every error into an RFC 9457 body,
``upload`` the streamed multipart parser and ``ingest`` the upload path (store,
analyse, commit at once). Routes stay thin and call plain functions: it may
import ``service.jobs``, ``service.pipeline``, ``service.store`` and the shared
modules below them; never ``service.cli``.
"""

from service.api.main import api_router

__all__ = ["api_router"]
