"""The ``/api/v1`` router gathering every resource's router."""

from fastapi import APIRouter

from service.api.routes import alarms, assets, baselines, commission, diagnoses, jobs, keys, recordings, webhooks

api_router = APIRouter(prefix="/api/v1")
for _module in (assets, commission, recordings, diagnoses, baselines, jobs, keys, alarms, webhooks):
    api_router.include_router(_module.router)
