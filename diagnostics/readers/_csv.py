"""Text tables: the dialect sniffed from the head, the table parsed by pandas' C reader."""

from __future__ import annotations

import io
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from diagnostics import trace_checks as checks
from diagnostics.errors import InvalidTraceError, TraceFormatError, TraceTooLargeError
from diagnostics.readers._channels import select_channel
from diagnostics.readers._names import is_time_name
from diagnostics.readers._rates import rate_from_time
from diagnostics.readers._source import Result, Source

#: Bytes of the head the dialect is read from.
_CSV_HEAD = 1 << 16


@dataclass(frozen=True)
class _Dialect:
    """How a CSV file is written, read from its head."""

    encoding: str
    delim: str | None
    decimal_comma: bool
    header: bool
    first: list[str]  # the first data-or-header line, split
    skip: int  # lines before the data rows
    comments: bool  # any ``#`` in the head


def read_csv(src: Source, channel: str | int | None) -> Result:
    # the dialect (delimiter, decimal comma, header) from the first 64 KiB; the table by
    # pandas' C reader (imported here: only CSV files pay for it)
    dialect = _dialect(src)
    checks.check_text_ends(_tail(src), src.label)
    table = csv_table(src, dialect.delim, dialect.decimal_comma, dialect.skip, dialect.encoding,
                      dialect.comments)
    if table.size == 0:
        raise InvalidTraceError(f"{src.label}: the CSV file holds no data rows")
    header, first = dialect.header, dialect.first
    ncol = table.shape[1]
    names = first if header and len(first) == ncol else [str(i) for i in range(ncol)]
    time_idx = _time_column(table, names, header)
    cols = {names[i]: table[:, i] for i in range(ncol) if i != time_idx}
    if not header:
        cols = {str(k): v for k, v in enumerate(cols.values())}
    if isinstance(channel, str) and channel.isdigit() and channel not in cols:
        channel = int(channel)
    name, voltage = select_channel(cols, channel, src.label)
    rate = None
    if time_idx is not None:
        rate = rate_from_time(table[:, time_idx], src.label, names[time_idx] if header else "t")
    chan = name if len(cols) > 1 or header else None
    return voltage, rate, chan


def _tail(src: Source, n: int = 256) -> bytes:
    """The last ``n`` bytes of the file."""
    if src.data is not None:
        return src.data[-n:]
    if src.path is None:
        return b""
    with src.path.open("rb") as fh:
        fh.seek(max(0, src.size - n))
        return fh.read(n)


def _head_lines(src: Source) -> tuple[list[str], str]:
    """The head's lines (a cut last line dropped) and their encoding."""
    raw_head = src.head(_CSV_HEAD)
    try:
        head = raw_head.decode("utf-8-sig")
        encoding = "utf-8-sig"
    except UnicodeDecodeError as exc:
        if exc.start >= len(raw_head) - 4 and len(raw_head) == _CSV_HEAD:  # a cut character
            head = raw_head[: exc.start].decode("utf-8-sig")
            encoding = "utf-8-sig"
        else:
            head = raw_head.decode("latin-1")
            encoding = "latin-1"
    all_lines = head.splitlines()
    if len(raw_head) == _CSV_HEAD:
        if len(all_lines) <= 1:
            raise TraceTooLargeError(
                f"{src.label}: no line break in the first {_CSV_HEAD // 1024} KiB; a trace table "
                f"has at most {checks.MAX_CSV_COLUMNS} columns"
            )
        all_lines = all_lines[:-1]  # the last line may be cut
    return all_lines, encoding


def _split(line: str, delim: str | None) -> list[str]:
    parts = line.split(delim) if delim else line.split()
    return [p.strip().strip('"').strip("'") for p in parts]


def _is_number(tok: str, decimal_comma: bool) -> bool:
    try:
        float(tok.replace(",", ".") if decimal_comma else tok)
        return True
    except ValueError:
        return False


def _dialect(src: Source) -> _Dialect:
    """Delimiter, decimal comma and header from the head; the table's claimed size checked."""
    all_lines, encoding = _head_lines(src)
    lines = [ln for ln in all_lines[:200] if ln.strip() and not ln.lstrip().startswith("#")][:50]
    if not lines:
        raise InvalidTraceError(f"{src.label}: the CSV file holds no data")
    sample = lines[1:] if len(lines) > 1 else lines
    delim: str | None = None
    for cand in ("\t", ";", ","):
        counts = {ln.count(cand) for ln in sample}
        if len(counts) == 1 and next(iter(counts)) > 0:
            delim = cand
            break
    decimal_comma = delim in ("\t", ";", None) and any(
        re.search(r"\d,\d", ln) for ln in sample
    ) and not any(re.search(r"\d\.\d", ln) for ln in sample)

    first = _split(lines[0], delim)
    widest = max(len(_split(ln, delim)) for ln in lines[:5])
    if widest > checks.MAX_CSV_COLUMNS:
        raise TraceTooLargeError(
            f"{src.label}: a line has {widest} columns; a trace table has at most "
            f"{checks.MAX_CSV_COLUMNS}"
        )
    header = not all(_is_number(tok, decimal_comma) for tok in first if tok)
    # the decoded size the whole file implies: values per byte of the head x file size
    body_lines = lines[1:] if header and len(lines) > 1 else lines
    head_bytes = sum(len(ln) + 1 for ln in body_lines)
    values = sum(len(_split(ln, delim)) for ln in body_lines)
    if head_bytes:
        checks.check_claim(8.0 * values / head_bytes * src.size, None, src.max_bytes,
                           src.label, "the CSV table")
    skip = 0
    if header:
        for i, ln in enumerate(all_lines):
            if ln.strip() and not ln.lstrip().startswith("#"):
                skip = i + 1
                break
    comments = any("#" in ln for ln in all_lines)
    return _Dialect(encoding, delim, decimal_comma, header, first, skip, comments)


def _time_column(table: np.ndarray, names: list[str], header: bool) -> int | None:
    """Index of the time column: a header named like time, else a uniformly increasing first column."""
    if header:
        for i, n in enumerate(names):
            if is_time_name(n):
                return i
    if table.shape[1] >= 2 and table.shape[0] >= 3:
        # an unnamed first column that increases uniformly is a time column
        t = table[:, 0]
        d = np.diff(t)
        if np.all(d > 0) and np.ptp(d) <= 0.5 * np.mean(d):
            return 0
    return None


def csv_table(
    src: Source, delim: str | None, decimal_comma: bool, skip: int, encoding: str,
    comments: bool,
) -> np.ndarray:
    """The numeric table of a CSV file, float64, shape (rows, columns), by pandas' C reader.

    ``#`` comments are honoured when the head has any, or when the fast pass without
    them meets one (comment handling halves the C reader's speed).
    """
    try:
        return csv_parse(src, delim, decimal_comma, skip, encoding, comments)
    except TraceFormatError:
        if comments:
            raise
        return csv_parse(src, delim, decimal_comma, skip, encoding, True)


def csv_parse(
    src: Source, delim: str | None, decimal_comma: bool, skip: int, encoding: str,
    comments: bool,
) -> np.ndarray:
    import pandas as pd

    options: dict[str, Any] = {
        "sep": delim if delim else r"\s+",
        "header": None,
        "skiprows": skip,
        "comment": "#" if comments else None,
        "decimal": "," if decimal_comma else ".",
        "quotechar": '"',
        "engine": "c",
        "skip_blank_lines": True,
        "dtype": np.float64,
        "encoding": encoding,
    }
    for attempt in (encoding, "latin-1"):
        options["encoding"] = attempt
        handle = io.BytesIO(src.data) if src.data is not None else src.path
        try:
            frame = pd.read_csv(handle, **options)
            break
        except UnicodeDecodeError:
            if attempt == "latin-1":
                raise
        except (ValueError, pd.errors.ParserError) as exc:
            text = str(exc)
            if len(text) > 200:
                text = text[:200] + "..."
            raise TraceFormatError(f"{src.label}: not a numeric CSV table ({text})") from None
        except pd.errors.EmptyDataError:
            return np.empty((0, 0))
    if frame.shape[1] > checks.MAX_CSV_COLUMNS:
        raise TraceTooLargeError(
            f"{src.label}: the table has {frame.shape[1]} columns; a trace table has at most "
            f"{checks.MAX_CSV_COLUMNS}"
        )
    table: np.ndarray = frame.to_numpy(dtype=np.float64)
    return table

