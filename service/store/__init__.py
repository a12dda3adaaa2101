"""Persistence: the only home of SQL and the ORM; what the service keeps and how it is looked up.

The engine and sessions (``db``: connect, migrate with the alembic history in
``migrations/``, frozen files that import no live code), the ORM rows (``models``),
the raw trace files stored under their SHA-256 (``traces``), and the queries and
writes for each resource, each a plain function taking a keyword-only ``session=``
(``assets``, ``recordings``, ``catalog``, ``diagnoses``, ``baselines``, ``history``,
``jobs``, ``keys``, ``trends``, ``alarms``, ``webhooks``, ``secrets``). The routes,
the pages and the jobs call these and never import ``models`` (an import-linter
contract). It may import SQLAlchemy and alembic, ``service.schemas``,
``service.config`` and ``service.errors``, and the libraries; never
``service.pipeline`` (its sibling: the store does not analyse), ``service.jobs``,
``service.intake``, ``service.api``, ``service.ui``, ``service.app`` or ``service.cli``.
"""
