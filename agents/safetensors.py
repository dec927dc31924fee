"""The safetensors format with numpy only: write float32 tensors, check a header, read the data.

A safetensors file is an 8-byte little-endian header length, a JSON header (each tensor's
``dtype``, ``shape`` and ``data_offsets``, and an optional ``__metadata__`` of strings), then the
raw little-endian data. The format has no code in it; this module never calls ``pickle`` or
``torch.load``. Files written here are byte-identical to what the ``safetensors`` package writes
for the same float32 tensors, and it reads them. Agent folders (:mod:`dhc_bench.agents.loading`)
keep their weights in this format.
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["MAX_HEADER", "read_safetensors", "read_safetensors_data", "read_safetensors_header", "write_safetensors"]

#: Largest header of any safetensors file read here [bytes].
MAX_HEADER: int = 16 * 1024 * 1024


def write_safetensors(
    path: str | Path, tensors: Mapping[str, np.ndarray], metadata: Mapping[str, str] | None = None
) -> None:
    """Write float32 tensors to a safetensors file (deterministic bytes for equal input).

    Parameters
    ----------
    path : str or Path
        File to write.
    tensors : mapping of str to numpy.ndarray
        Named arrays; stored as little-endian float32, in sorted name order.
    metadata : mapping of str to str, optional
        The header's ``__metadata__`` (string values only, per the format).
    """
    header: dict[str, Any] = {}
    if metadata:
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in metadata.items()):
            raise ValueError("safetensors metadata must map str to str")
        header["__metadata__"] = dict(sorted(metadata.items()))
    chunks: list[bytes] = []
    offset = 0
    for name in sorted(tensors):
        arr = np.ascontiguousarray(np.asarray(tensors[name], dtype="<f4"))
        data = arr.tobytes()
        header[name] = {"dtype": "F32", "shape": list(arr.shape), "data_offsets": [offset, offset + len(data)]}
        chunks.append(data)
        offset += len(data)
    hbytes = json.dumps(header, separators=(",", ":")).encode("utf-8")
    hbytes += b" " * (-len(hbytes) % 8)  # align the data to 8 bytes, as the reference writer does
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(hbytes)))
        f.write(hbytes)
        for c in chunks:
            f.write(c)


def _header_error(path: str | Path, msg: str) -> ValueError:
    return ValueError(f"{Path(path).name}: {msg}")


def read_safetensors_header(path: str | Path, max_header: int = MAX_HEADER) -> tuple[dict[str, Any], int, int]:
    """Read and check the header of a float32 safetensors file, without reading its data.

    Every tensor must be ``F32`` with a list of non-negative integer dimensions, and the tensors'
    ``data_offsets`` must tile the data buffer exactly (no holes, no overlaps, nothing after), as
    the format requires.

    Parameters
    ----------
    path : str or Path
        The file.
    max_header : int
        Largest header accepted [bytes].

    Returns
    -------
    tuple
        ``(header, header_length, file_size)``: the JSON header (``__metadata__`` included), its
        length [bytes] and the file's size [bytes]; the data starts at ``8 + header_length``.
    """
    p = Path(path)
    size = p.stat().st_size
    if size < 8:
        raise _header_error(p, "not a safetensors file (shorter than its 8-byte header length)")
    with open(p, "rb") as f:
        (n,) = struct.unpack("<Q", f.read(8))
        if n > max_header or 8 + n > size:
            raise _header_error(p, f"bad safetensors header length {n} (file of {size} bytes, limit {max_header})")
        raw = f.read(n)
    try:
        header = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise _header_error(p, f"safetensors header is not valid JSON ({exc})") from None
    if not isinstance(header, dict):
        raise _header_error(p, "safetensors header must be a JSON object")
    meta = header.get("__metadata__", {})
    if meta is not None and not (isinstance(meta, dict) and all(isinstance(v, str) for v in meta.values())):
        raise _header_error(p, "safetensors __metadata__ must map str to str")
    spans = []
    for name, desc in header.items():
        if name == "__metadata__":
            continue
        if not isinstance(desc, dict) or desc.get("dtype") != "F32":
            raise _header_error(p, f"tensor {name!r} must have dtype F32, got {desc!r}")
        shape = desc.get("shape")
        offs = desc.get("data_offsets")
        if not (isinstance(shape, list) and all(type(s) is int and s >= 0 for s in shape)):
            raise _header_error(p, f"tensor {name!r} has a bad shape {shape!r}")
        if not (
            isinstance(offs, list)
            and len(offs) == 2
            and all(isinstance(o, int) and not isinstance(o, bool) for o in offs)
        ):
            raise _header_error(p, f"tensor {name!r} has bad data_offsets {offs!r}")
        begin, end = offs
        if not (0 <= begin <= end) or end - begin != 4 * math.prod(shape):
            raise _header_error(p, f"tensor {name!r} data_offsets {offs} do not fit shape {shape} (float32)")
        spans.append((begin, end, name))
    data_len = size - 8 - n
    pos = 0
    for begin, end, name in sorted(spans):
        if begin != pos:
            raise _header_error(p, f"tensor {name!r} data_offsets start at {begin}, expected {pos} (hole or overlap)")
        pos = end
    if pos != data_len:
        raise _header_error(p, f"tensors' data_offsets cover {pos} bytes, but the file holds {data_len} data bytes")
    return header, n, size


def read_safetensors(path: str | Path, max_bytes: int | None = None) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Read a float32 safetensors file with numpy (no pickle, no code execution).

    The header is read and checked first (:func:`read_safetensors_header`); the data is read
    only if the header is sound.

    Parameters
    ----------
    path : str or Path
        The file.
    max_bytes : int, optional
        Largest file accepted [bytes], checked before anything is read.

    Returns
    -------
    tuple
        ``(tensors, metadata)``: float32 arrays by name, and the header's ``__metadata__``.
    """
    p = Path(path)
    if max_bytes is not None and p.stat().st_size > max_bytes:
        raise _header_error(p, f"file of {p.stat().st_size} bytes is larger than the limit of {max_bytes} bytes")
    header, n, _ = read_safetensors_header(p)
    tensors, _ = read_safetensors_data(p, header, n)
    meta = header.get("__metadata__") or {}
    return tensors, {str(k): str(v) for k, v in dict(meta).items()}


def read_safetensors_data(
    path: str | Path, header: Mapping[str, Any], header_length: int
) -> tuple[dict[str, np.ndarray], str]:
    """The tensors of a file whose header :func:`read_safetensors_header` checked, and the file's SHA-256.

    The file is read once, for both.

    Parameters
    ----------
    path : str or Path
        The file.
    header : mapping
        Its checked header (the first value :func:`read_safetensors_header` returns).
    header_length : int
        The header's length [bytes] (the second value).

    Returns
    -------
    tensors : dict of str to numpy.ndarray
        Float32 arrays by name.
    sha256 : str
        Hex SHA-256 of the whole file.
    """
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        head = f.read(8 + header_length)
        digest.update(head)
        buf = f.read()
    digest.update(buf)
    out: dict[str, np.ndarray] = {}
    for name, desc in header.items():
        if name == "__metadata__":
            continue
        begin, _ = desc["data_offsets"]
        shape = desc["shape"]
        flat = np.frombuffer(buf, dtype="<f4", count=math.prod(shape), offset=begin)
        out[name] = flat.reshape(shape).astype(np.float32)
    return out, digest.hexdigest()
