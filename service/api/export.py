"""CSV export of the JSON listings, for the engineer's own tools (spreadsheets, pandas, MATLAB).

An endpoint that exports answers CSV instead of JSON when asked with ``?format=csv``
or ``Accept: text/csv`` (same auth, same filters and paging as its JSON). The first
row names every column with its unit in brackets (``value [deg/s]``, ``time [s]``,
``recorded_at [UTC]``); times are ISO 8601 in UTC, numbers are written in full
(``repr``: they read back bit for bit), a missing value is an empty cell. When more
pages follow, the header ``X-Next-Cursor`` holds the JSON's ``next_cursor``.
"""

from __future__ import annotations

import csv
import datetime as dt
import io
from collections.abc import Iterable, Sequence
from typing import Annotated, Any, Literal

from fastapi import Query, Request
from fastapi.responses import Response

__all__ = ["CSV_RESPONSES", "CsvFormat", "csv_response", "csv_text", "wants_csv"]

#: ``?format=`` of an exporting endpoint.
CsvFormat = Annotated[
    Literal["json", "csv"] | None,
    Query(description="csv: the same rows as CSV with a header naming units (also Accept: text/csv)"),
]
#: The OpenAPI ``responses`` entry of an endpoint that can answer CSV.
CSV_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {"content": {"text/csv": {"schema": {"type": "string"}}},
          "description": "The rows as CSV (with ?format=csv or Accept: text/csv)"},
}


def wants_csv(request: Request, fmt: str | None) -> bool:
    """Whether the caller asked for CSV: ``?format=csv``, or ``Accept: text/csv`` without ``?format=json``."""
    if fmt is not None:
        return fmt == "csv"
    accept = request.headers.get("accept", "")
    return "text/csv" in accept.lower()


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, dt.datetime):
        return v.astimezone(dt.UTC).isoformat().replace("+00:00", "Z")
    return str(v)


def csv_text(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """CSV text: the header, then one line per row (``\\r\\n`` line ends, RFC 4180).

    Examples
    --------
    >>> csv_text(["time [s]", "ias [deg/s]"], [(0.0, 1.5), (0.001, None)]).splitlines()
    ['time [s],ias [deg/s]', '0.0,1.5', '0.001,']
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\r\n")
    w.writerow(header)
    for r in rows:
        w.writerow([_cell(v) for v in r])
    return buf.getvalue()


def csv_response(header: Sequence[str], rows: Iterable[Sequence[Any]], *, filename: str,
                 next_cursor: str | None = None) -> Response:
    """A ``text/csv`` download of ``rows`` under ``header`` (UTF-8), named ``filename``."""
    headers = {"Content-Disposition": f'attachment; filename="{filename}"'}
    if next_cursor:
        headers["X-Next-Cursor"] = next_cursor
    return Response(csv_text(header, rows).encode("utf-8"), media_type="text/csv; charset=utf-8", headers=headers)
