"""API keys (admin only): create (the secret is shown once), list, revoke."""

from __future__ import annotations

from fastapi import APIRouter

from service.api.deps import AdminKeyDep, SessionDep
from service.api.problems import problem_responses
from service.api.routes._ids import RowId
from service.schemas import ApiKeyCreate, ApiKeyCreated, ApiKeyList, ApiKeyPublic
from service.store.keys import create_key, list_keys, revoke_key

router = APIRouter(prefix="/keys", tags=["keys"], responses=problem_responses(400, 401, 403, 422))


@router.post("", status_code=201, operation_id="create_key")
def create_key_route(body: ApiKeyCreate, session: SessionDep, _key: AdminKeyDep) -> ApiKeyCreated:
    """Create a key; the response carries the secret, this once."""
    with session.begin():
        issued = create_key(session=session, role=body.role, name=body.name)
    return ApiKeyCreated(
        **ApiKeyPublic.model_validate(issued.record).model_dump(), key=issued.secret
    )


@router.get("", operation_id="list_keys")
def list_keys_route(session: SessionDep, _key: AdminKeyDep) -> ApiKeyList:
    """Every key (never the secrets)."""
    rows = list_keys(session=session)
    return ApiKeyList(data=[ApiKeyPublic.model_validate(r) for r in rows], count=len(rows))


@router.delete("/{key_id}", operation_id="revoke_key", responses=problem_responses(404, 409))
def revoke_key_route(key_id: RowId, session: SessionDep, _key: AdminKeyDep) -> ApiKeyPublic:
    """Revoke a key (the last active admin key cannot be revoked)."""
    with session.begin():
        key = revoke_key(session=session, key_id=key_id)
    return ApiKeyPublic.model_validate(key)
