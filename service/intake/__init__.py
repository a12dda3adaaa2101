"""What both HTTP faces take in: a streamed trace upload and its ingest (store, analyse, commit at once).

``upload`` parses a ``multipart/form-data`` body chunk by chunk into a pending trace,
``ingest`` validates the form and runs the upload path. The API's
``POST /api/v1/recordings`` and the web page's upload both call it, so neither
imports the other. It may import ``service.jobs``, ``service.pipeline``,
``service.store`` and the shared modules below them; never ``service.api``,
``service.ui``, ``service.app`` or ``service.cli``.
"""
