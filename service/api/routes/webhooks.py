"""Webhooks: the delivery log (admin), newest first."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query

from service.api.deps import AdminKeyDep, SessionDep
from service.api.problems import problem_responses
from service.schemas import WebhookDeliveryList
from service.store.webhooks import list_deliveries

router = APIRouter(prefix="/webhooks", tags=["webhooks"], responses=problem_responses(400, 401, 403, 422))


@router.get("/deliveries", operation_id="list_webhook_deliveries")
def list_webhook_deliveries_route(
    session: SessionDep,
    _key: AdminKeyDep,
    status: Annotated[Literal["pending", "delivered", "failed"] | None, Query()] = None,
    alarm_id: Annotated[int | None, Query(ge=1, le=2**31 - 1)] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    before_id: Annotated[
        int | None, Query(ge=1, le=2**31 - 1, description="next_before_id of the previous page")
    ] = None,
) -> WebhookDeliveryList:
    """Every webhook delivery with its outcome (admin): status, attempts, the last HTTP status and error.

    A redirect answer is never followed and shows as ``failed`` with the 3xx code; a
    receiver that did not answer within ``IASMON_WEBHOOK_TIMEOUT_S`` as a time-out error.
    """
    return list_deliveries(session=session, status=status, alarm_id=alarm_id, limit=limit, before_id=before_id)
