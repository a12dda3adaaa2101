"""Path parameter types shared by the routers."""

from typing import Annotated

from fastapi import Path

#: A row id (a 32-bit positive integer, the range of the id columns).
RowId = Annotated[int, Path(ge=1, le=2**31 - 1, description="Row id")]
