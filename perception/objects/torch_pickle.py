"""Read PyTorch checkpoints (``.pth``) into numpy arrays without importing torch.

Two on-disk formats exist:

- the legacy format (torch < 1.6): several pickles in one stream — a magic number, the
  protocol version, system info, the object pickle (tensors reference storages by
  persistent id), the list of storage keys — followed by each storage's raw bytes, each
  preceded by its element count as little-endian int64;
- the zip format (torch >= 1.6): ``<archive>/data.pkl`` plus one file per storage in
  ``<archive>/data/<key>``.

The unpickler is restricted: it resolves only ``collections.OrderedDict``, the torch
storage types and the tensor-rebuild functions, so a malicious checkpoint cannot run code.
Anything else raises :class:`CheckpointError`.
"""

from __future__ import annotations

import collections
import io
import pickle
import struct
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.typing as npt

LEGACY_MAGIC = 0x1950A86A20F9469CFC6C

_STORAGE_DTYPES: dict[str, np.dtype[Any]] = {
    "FloatStorage": np.dtype("<f4"),
    "DoubleStorage": np.dtype("<f8"),
    "HalfStorage": np.dtype("<f2"),
    "LongStorage": np.dtype("<i8"),
    "IntStorage": np.dtype("<i4"),
    "ShortStorage": np.dtype("<i2"),
    "CharStorage": np.dtype("i1"),
    "ByteStorage": np.dtype("u1"),
    "BoolStorage": np.dtype("?"),
}


class CheckpointError(ValueError):
    """The file is not a PyTorch checkpoint this reader supports, or it is corrupt."""


@dataclass
class _Storage:
    dtype: np.dtype[Any]
    key: str
    numel: int
    data: npt.NDArray[Any] | None = None


@dataclass(frozen=True)
class _TensorRef:
    storage: _Storage
    offset: int
    size: tuple[int, ...]
    stride: tuple[int, ...]

    def materialise(self) -> npt.NDArray[Any]:
        data = self.storage.data
        if data is None:
            raise CheckpointError(f"storage {self.storage.key} has no data")
        n = int(np.prod(self.size)) if self.size else 1
        if n == 0:
            return np.zeros(self.size, data.dtype)
        last = self.offset + sum((s - 1) * st for s, st in zip(self.size, self.stride, strict=True))
        if self.offset < 0 or last >= data.size or any(st < 0 for st in self.stride):
            raise CheckpointError(f"tensor view {self.size}/{self.stride} runs past its storage")
        item = data.itemsize
        view = np.lib.stride_tricks.as_strided(
            data[self.offset :], shape=self.size, strides=tuple(st * item for st in self.stride)
        )
        return np.ascontiguousarray(view)


def _rebuild_tensor(storage: _Storage, offset: int, size: Any, stride: Any, *_: Any) -> _TensorRef:
    if not isinstance(storage, _Storage):
        raise CheckpointError("tensor rebuilt from something that is not a storage")
    return _TensorRef(storage, int(offset), tuple(int(s) for s in size), tuple(int(s) for s in stride))


def _rebuild_parameter(data: _TensorRef, *_: Any) -> _TensorRef:
    return data


class _Unpickler(pickle.Unpickler):
    def __init__(self, file: IO[bytes], storages: dict[str, _Storage]) -> None:
        super().__init__(file)
        self._storages = storages

    def find_class(self, module: str, name: str) -> Any:
        allowed: dict[tuple[str, str], Callable[..., Any] | str] = {
            ("collections", "OrderedDict"): collections.OrderedDict,
            ("torch._utils", "_rebuild_tensor_v2"): _rebuild_tensor,
            ("torch._utils", "_rebuild_tensor"): _rebuild_tensor,
            ("torch._utils", "_rebuild_parameter"): _rebuild_parameter,
        }
        if (module, name) in allowed:
            return allowed[(module, name)]
        if module == "torch" and name in _STORAGE_DTYPES:
            return name
        raise CheckpointError(f"checkpoint references {module}.{name}, which this reader does not allow")

    def persistent_load(self, pid: Any) -> _Storage:
        if not (isinstance(pid, tuple) and len(pid) >= 5 and pid[0] == "storage"):
            raise CheckpointError(f"unexpected persistent id {pid!r:.80}")
        _, stype, key, _location, numel = pid[:5]
        if stype not in _STORAGE_DTYPES:
            raise CheckpointError(f"unsupported storage type {stype!r}")
        key = str(key)
        if key not in self._storages:
            self._storages[key] = _Storage(_STORAGE_DTYPES[stype], key, int(numel))
        return self._storages[key]


def _to_arrays(obj: Any) -> Any:
    if isinstance(obj, _TensorRef):
        return obj.materialise()
    if isinstance(obj, dict):
        return {k: _to_arrays(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return type(obj)(_to_arrays(v) for v in obj)
    return obj


def _load_legacy(f: IO[bytes]) -> Any:
    storages: dict[str, _Storage] = {}
    if _Unpickler(f, storages).load() != LEGACY_MAGIC:
        raise CheckpointError("not a PyTorch checkpoint (bad magic number)")
    if _Unpickler(f, storages).load() != 1001:
        raise CheckpointError("unsupported legacy protocol version")
    info = _Unpickler(f, storages).load()
    if not isinstance(info, dict) or not info.get("little_endian", False):
        raise CheckpointError("only little-endian checkpoints are supported")
    obj = _Unpickler(f, storages).load()
    keys = _Unpickler(f, storages).load()
    for key in keys:
        st = storages.get(str(key))
        if st is None:
            raise CheckpointError(f"storage {key} listed but never referenced")
        head = f.read(8)
        if len(head) != 8:
            raise CheckpointError("file truncated in the storage section")
        (n,) = struct.unpack("<q", head)
        raw = f.read(n * st.dtype.itemsize)
        if n < 0 or len(raw) != n * st.dtype.itemsize:
            raise CheckpointError(f"file truncated in storage {key}")
        st.data = np.frombuffer(raw, st.dtype)
    return obj, storages


def _load_zip(path: Path) -> Any:
    storages: dict[str, _Storage] = {}
    with zipfile.ZipFile(path) as zf:
        pkl = [n for n in zf.namelist() if n.endswith("/data.pkl") or n == "data.pkl"]
        if not pkl:
            raise CheckpointError(f"{path}: zip without data.pkl, not a PyTorch checkpoint")
        prefix = pkl[0][: -len("data.pkl")]
        obj = _Unpickler(io.BytesIO(zf.read(pkl[0])), storages).load()
        for key, st in storages.items():
            raw = zf.read(f"{prefix}data/{key}")
            if len(raw) < st.numel * st.dtype.itemsize:
                raise CheckpointError(f"storage {key} is shorter than declared")
            st.data = np.frombuffer(raw[: st.numel * st.dtype.itemsize], st.dtype)
    return obj, storages


def load_checkpoint(path: str | Path) -> dict[str, npt.NDArray[Any]]:
    """Load a PyTorch state dict (legacy or zip format) as ``{name: contiguous numpy array}``.

    Nested containers (e.g. ``{"state_dict": {...}}``) are unwrapped when they hold the
    tensors. Raises :class:`CheckpointError` for anything that is not a supported checkpoint.
    """
    p = Path(path)
    if not p.is_file():
        raise CheckpointError(f"checkpoint not found: {p}")
    try:
        if zipfile.is_zipfile(p):
            obj, _ = _load_zip(p)
        else:
            with p.open("rb") as f:
                obj, _ = _load_legacy(f)
        out = _to_arrays(obj)
    except CheckpointError:
        raise
    except (pickle.UnpicklingError, EOFError, zipfile.BadZipFile, KeyError, ValueError, struct.error) as exc:
        raise CheckpointError(f"{p}: corrupt or unsupported checkpoint ({exc})") from exc
    if isinstance(out, dict) and "state_dict" in out and isinstance(out["state_dict"], dict):
        out = out["state_dict"]
    if not isinstance(out, dict) or not all(isinstance(v, np.ndarray) for v in out.values()):
        raise CheckpointError(f"{p}: does not hold a flat state dict of tensors")
    return out
