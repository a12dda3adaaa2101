"""HTTP API of the service: one router per resource under ``/api/v1``."""

from service.api.main import api_router

__all__ = ["api_router"]
