"""Trace store: SHA-256 names, temp file + rename, undo on a failed transaction."""

from __future__ import annotations

import ctypes
import errno
import hashlib
import mmap
import os
from pathlib import Path

import pytest

from service.store.traces import TraceStore


def _files(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


def _resident_fraction(path: Path) -> float:
    """The share of ``path``'s pages in the page cache, as the kernel reports it (``mincore(2)``)."""
    size = path.stat().st_size
    pages = -(-size // mmap.PAGESIZE)
    vec = (ctypes.c_ubyte * pages)()
    libc = ctypes.CDLL(None, use_errno=True)
    with open(path, "rb") as f, mmap.mmap(f.fileno(), size, access=mmap.ACCESS_COPY) as m:
        view = (ctypes.c_char * size).from_buffer(m)  # a private mapping: no page of it is read here
        try:
            if libc.mincore(ctypes.c_void_p(ctypes.addressof(view)), ctypes.c_size_t(size), vec) != 0:
                pytest.skip(f"mincore failed: {os.strerror(ctypes.get_errno())}")
        finally:
            del view
    return sum(v & 1 for v in vec) / pages


def _written(path: Path, data: bytes) -> Path:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    return path


class TestTraceStore:
    def test_hash_and_place(self, tmp_path: Path) -> None:
        store = TraceStore(tmp_path)
        p = store.new_upload()
        p.write([b"abc", b"def"])
        assert p.path.parent == store.tmp_dir
        with store.placed(p) as final:
            pass
        digest = hashlib.sha256(b"abcdef").hexdigest()
        assert p.sha256 == digest and p.size_bytes == 6
        assert final == tmp_path / digest[:2] / digest[2:4] / digest
        assert final.read_bytes() == b"abcdef"
        assert _files(tmp_path) == [str(final.relative_to(tmp_path))]
        assert list(store.iter_digests()) == [digest]

    def test_failure_removes_new_file(self, tmp_path: Path) -> None:
        store = TraceStore(tmp_path)
        p = store.new_upload()
        p.write([b"payload"])
        with pytest.raises(RuntimeError), store.placed(p) as final:
            assert final.is_file()
            raise RuntimeError("commit failed")
        assert _files(tmp_path) == []

    def test_failure_keeps_existing_identical_file(self, tmp_path: Path) -> None:
        store = TraceStore(tmp_path)
        first = store.new_upload()
        first.write([b"same"])
        with store.placed(first) as final:
            pass
        second = store.new_upload()
        second.write([b"same"])
        with pytest.raises(RuntimeError), store.placed(second):
            raise RuntimeError("commit failed")
        assert final.read_bytes() == b"same"
        assert _files(tmp_path) == [str(final.relative_to(tmp_path))]

    @pytest.mark.skipif(not hasattr(os, "posix_fadvise"), reason="no posix_fadvise on this system")
    def test_a_placed_trace_leaves_the_page_cache(self, tmp_path: Path) -> None:
        # An archived trace is written once and read rarely: its pages go back to the kernel, not
        # kept cached beside the database's. The kernel's own residency report is the truth; a file
        # written the plain way in the same directory shows that this filesystem keeps pages cached
        # and drops them when told (tmpfs keeps them whatever it is told: skipped).
        data = os.urandom(4 * 2**20)
        kept = _written(tmp_path / "plain.bin", data)
        if _resident_fraction(kept) < 0.9:
            pytest.skip("this filesystem does not keep a written file's pages cached")
        dropped = _written(tmp_path / "advised.bin", data)
        with open(dropped, "rb") as f:
            os.posix_fadvise(f.fileno(), 0, 0, os.POSIX_FADV_DONTNEED)
        if _resident_fraction(dropped) > 0.1:
            pytest.skip("this filesystem keeps its pages when advised to drop them")
        store = TraceStore(tmp_path / "store", spool_bytes=2**30)
        p = store.new_upload()
        p.write([data[i:i + 2**20] for i in range(0, len(data), 2**20)])
        assert _resident_fraction(p.to_file()) > 0.9  # the analysis reads the upload from the cache
        with store.placed(p) as final:
            pass
        assert _resident_fraction(kept) > 0.9
        assert _resident_fraction(final) < 0.1
        assert final.read_bytes() == data

    def test_a_refused_cache_advice_still_places_the_trace(self, tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
        def refuse(fd: int, offset: int, length: int, advice: int) -> None:
            raise OSError(errno.EINVAL, "advice not supported")

        monkeypatch.setattr(os, "posix_fadvise", refuse, raising=False)
        store = TraceStore(tmp_path)
        p = store.new_upload()
        p.write([b"payload"])
        with store.placed(p) as final:
            pass
        assert final.read_bytes() == b"payload"
        assert _files(tmp_path) == [str(final.relative_to(tmp_path))]

    def test_discard(self, tmp_path: Path) -> None:
        store = TraceStore(tmp_path)
        p = store.new_upload()
        p.write([b"x"])
        p.discard()
        p.discard()  # idempotent
        assert _files(tmp_path) == []

    @pytest.mark.parametrize("bad", ["", "../etc/passwd", "g" * 64, "A" * 64, "a" * 63])
    def test_only_hex_digests_make_paths(self, tmp_path: Path, bad: str) -> None:
        with pytest.raises(ValueError, match="SHA-256"):
            TraceStore(tmp_path).path_for(bad)

    def test_clean_tmp(self, tmp_path: Path) -> None:
        store = TraceStore(tmp_path)
        left = store.new_upload()
        left.write([b"half an upload"])
        assert store.clean_tmp() == 1
        assert _files(tmp_path) == []
