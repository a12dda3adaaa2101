"""Recognising a trace format from its first bytes (a file name's extension is only a hint)."""

from __future__ import annotations

from pathlib import Path

#: File-name extension -> the format it suggests.
EXTENSIONS = {
    ".csv": "csv",
    ".txt": "csv",
    ".tsv": "csv",
    ".dat": "csv",
    ".npy": "npy",
    ".npz": "npz",
    ".wav": "wav",
    ".wave": "wav",
    ".mat": "mat",
    ".tdms": "tdms",
    ".h5": "hdf5",
    ".hdf5": "hdf5",
    ".hdf": "hdf5",
}


def sniff_format(head: bytes, *, filename: str | None = None) -> str | None:
    """Recognise a trace format from the first bytes of its content.

    Parameters
    ----------
    head : bytes
        At least the first 1024 bytes (fewer for a short file).
    filename : str, optional
        A hint used only when the content is not recognised; as every binary
        format has a signature, only a text extension (``.csv``, ``.txt``) can
        make a difference.

    Returns
    -------
    str or None
        One of :data:`TRACE_FORMATS`, or ``None`` when unknown.
    """
    if head[:4] == b"RIFF" and head[8:12] == b"WAVE":
        return "wav"
    if head[:4] == b"RF64" and head[8:12] == b"WAVE":
        return "wav"
    if head[:6] == b"\x93NUMPY":
        return "npy"
    if head[:4] == b"PK\x03\x04":
        return "npz"
    if head[:4] == b"TDSm":
        return "tdms"
    if head[:8] == b"\x89HDF\r\n\x1a\n":
        return "hdf5"
    if head[:10] == b"MATLAB 5.0" or head[:10] == b"MATLAB 7.3":
        return "mat"
    if len(head) > 520 and head[512:520] == b"\x89HDF\r\n\x1a\n":
        return "hdf5"
    if head and _looks_like_text(head):
        return "csv"
    # every binary format has a signature, so a name can only vouch for text
    if filename and EXTENSIONS.get(Path(filename).suffix.lower()) == "csv":
        return "csv"
    return None


def _looks_like_text(head: bytes) -> bool:
    sample = head[:4096]
    if b"\x00" in sample:
        return False
    try:
        sample.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(sample) - 4:  # a cut multi-byte character at the end is fine
            try:
                sample.decode("latin-1")
            except UnicodeDecodeError:
                return False
            return all(b >= 9 for b in sample)
    return True
