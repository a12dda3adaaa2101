"""``iasmon upload``'s digest cache: a digest is reused only for the unchanged file, never for changed bytes.

Truth: ``hashlib.sha256`` of the bytes each test wrote, computed here.
"""

from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

import pytest

from service.cli import digest_cache
from service.cli.digest_cache import DigestCache, default_folder


def _written(path: Path, data: bytes) -> str:
    path.write_bytes(data)
    return hashlib.sha256(data).hexdigest()


@pytest.fixture
def no_margin(monkeypatch: pytest.MonkeyPatch) -> None:
    """Files hashed as soon as they are written are kept (the racy margin is tested on its own)."""
    monkeypatch.setattr(digest_cache, "RACY_MARGIN_S", 0.0)


def _next_tick(path: Path) -> None:
    """Wait until a write to ``path`` would get another status-change time than its last one."""
    before = path.stat().st_ctime_ns
    probe = path.with_suffix(".tick")
    while True:
        time.sleep(0.005)
        probe.write_bytes(b"")
        if probe.stat().st_ctime_ns > before:
            return


def test_a_file_hashed_once_is_answered_from_the_cache(tmp_path: Path, no_margin: None) -> None:
    cache = DigestCache(tmp_path / "cache")
    truth = _written(tmp_path / "a.npy", b"trace bytes" * 1000)
    assert cache.sha256(tmp_path / "a.npy") == (truth, False)
    assert cache.sha256(tmp_path / "a.npy") == (truth, True)
    assert cache.sha256(tmp_path / "a.npy", rehash=True) == (truth, False)
    # the same file by another name (a symbolic link) is the same entry
    (tmp_path / "link.npy").symlink_to(tmp_path / "a.npy")
    assert cache.sha256(tmp_path / "link.npy") == (truth, True)


def test_changed_bytes_are_hashed_again_even_with_the_size_and_modification_time_put_back(
        tmp_path: Path, no_margin: None) -> None:
    cache = DigestCache(tmp_path / "cache")
    path = tmp_path / "a.npy"
    _written(path, b"A" * 4096)
    first = path.stat()
    cache.sha256(path)
    _next_tick(path)
    truth = _written(path, b"B" * 4096)  # same size, same inode
    os.utime(path, ns=(first.st_atime_ns, first.st_mtime_ns))  # as cp -p or rsync -t would
    now = path.stat()
    assert (now.st_ino, now.st_size, now.st_mtime_ns) == (first.st_ino, first.st_size, first.st_mtime_ns)
    assert now.st_ctime_ns != first.st_ctime_ns
    assert cache.sha256(path) == (truth, False)
    assert cache.sha256(path) == (truth, True)


def test_a_file_replaced_under_its_name_is_hashed_again(tmp_path: Path, no_margin: None) -> None:
    cache = DigestCache(tmp_path / "cache")
    path = tmp_path / "a.npy"
    _written(path, b"A" * 100)
    cache.sha256(path)
    truth = _written(tmp_path / "b.npy", b"C" * 100)
    os.replace(tmp_path / "b.npy", path)  # another inode
    assert cache.sha256(path) == (truth, False)


def test_a_file_changed_within_the_margin_of_its_hash_is_not_kept(tmp_path: Path) -> None:
    """A hash that began less than RACY_MARGIN_S after the file's last change keeps no digest: a write in
    the same clock tick as the hash could leave every time as it was."""
    cache = DigestCache(tmp_path / "cache")
    truth = _written(tmp_path / "a.npy", b"fresh" * 100)
    assert cache.sha256(tmp_path / "a.npy") == (truth, False)
    assert cache.sha256(tmp_path / "a.npy") == (truth, False)
    assert not list((tmp_path / "cache").glob("*.json"))


def test_the_margin_is_measured_from_the_last_change(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cache = DigestCache(tmp_path / "cache")
    path = tmp_path / "a.npy"
    truth = _written(path, b"x" * 64)
    changed = max(path.stat().st_mtime_ns, path.stat().st_ctime_ns)
    margin_ns = int(digest_cache.RACY_MARGIN_S * 1e9)
    monkeypatch.setattr(digest_cache.time, "time_ns", lambda: changed + margin_ns - 1)
    assert cache.sha256(path) == (truth, False)
    assert cache.sha256(path) == (truth, False)
    monkeypatch.setattr(digest_cache.time, "time_ns", lambda: changed + margin_ns)
    assert cache.sha256(path) == (truth, False)
    assert cache.sha256(path) == (truth, True)


@pytest.mark.parametrize("damage", ["garbled", "other-path", "not-a-folder"])
def test_a_cache_that_cannot_be_read_or_written_is_a_miss(tmp_path: Path, no_margin: None, damage: str) -> None:
    folder = tmp_path / "cache"
    cache = DigestCache(folder)
    path = tmp_path / "a.npy"
    truth = _written(path, b"y" * 64)
    if damage == "not-a-folder":
        folder.write_bytes(b"")
    else:
        cache.sha256(path)
        (entry,) = folder.glob("*.json")
        entry.write_text("{not json" if damage == "garbled" else entry.read_text().replace("a.npy", "b.npy"))
    assert cache.sha256(path) == (truth, False)


def test_forget_removes_the_entry(tmp_path: Path, no_margin: None) -> None:
    cache = DigestCache(tmp_path / "cache")
    truth = _written(tmp_path / "a.npy", b"z" * 64)
    cache.sha256(tmp_path / "a.npy")
    cache.forget(tmp_path / "a.npy")
    assert cache.sha256(tmp_path / "a.npy") == (truth, False)
    cache.forget(tmp_path / "never-sent.npy")  # nothing kept: nothing to do


def test_the_oldest_entries_beyond_the_limit_are_removed(tmp_path: Path, no_margin: None,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(digest_cache, "MAX_ENTRIES", 3)
    cache = DigestCache(tmp_path / "cache")
    for i in range(5):
        _written(tmp_path / f"{i}.npy", bytes([i]) * 10)
        cache.sha256(tmp_path / f"{i}.npy")
        entry = cache._entry(os.path.realpath(tmp_path / f"{i}.npy"))
        os.utime(entry, ns=(i * 10**9, i * 10**9))  # written in this order, whatever the clock's tick
    kept = [cache._entry(os.path.realpath(tmp_path / f"{i}.npy")).is_file() for i in range(5)]
    assert kept == [False, False, True, True, True]
    assert cache.sha256(tmp_path / "4.npy")[1]


def test_the_folder_from_the_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(digest_cache.ENV, "off")
    assert default_folder() is None
    monkeypatch.setenv(digest_cache.ENV, str(tmp_path / "d"))
    assert default_folder() == tmp_path / "d"
    monkeypatch.delenv(digest_cache.ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_folder() == tmp_path / "xdg" / "iasmon" / "upload-digests"
