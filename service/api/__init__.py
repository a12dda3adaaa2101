"""The HTTP face of the service: the ``/api/v1`` routes and what they share.

``deps`` the ``Annotated`` dependencies (sessions, settings, API-key guards),
``main`` and ``routes/`` one router per resource under ``/api/v1``, ``problems`` the
one handler turning every error into an RFC 9457 body, ``limits`` the request-body
limits, ``docs`` the offline ``/docs`` and ``/redoc``, ``summaries`` the OpenAPI
summaries. Uploads are taken in by :mod:`service.intake`; :mod:`service.app` builds
the application and mounts this package beside the web pages (:mod:`service.ui`),
which it never imports. Routes stay thin and call plain functions: it may import
``service.intake``, ``service.jobs``, ``service.pipeline``, ``service.store`` and the
shared modules below them; never ``service.ui``, ``service.app`` or ``service.cli``.
"""

from service.api.main import api_router

__all__ = ["api_router"]
