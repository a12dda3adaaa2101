"""The ``/api/v1`` router gathering every resource's router."""

from fastapi import APIRouter, Depends

from service.api.deps import refuse_unknown_query
from service.api.problems import problem_responses
from service.api.routes import alarms, assets, baselines, commission, diagnoses, jobs, keys, recordings, webhooks

# 404 on every operation: a path id, or a name or id in the query or body, that names nothing
api_router = APIRouter(prefix="/api/v1", dependencies=[Depends(refuse_unknown_query)],
                       responses=problem_responses(404))
for _module in (assets, commission, recordings, diagnoses, baselines, jobs, keys, alarms, webhooks):
    api_router.include_router(_module.router)
