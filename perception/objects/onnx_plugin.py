"""Loading a plug-in ONNX model (classifier or detector): its labels, session and input size."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .efficientnet import ModelError


@dataclass(frozen=True)
class OnnxPlugin:
    labels: tuple[str, ...]
    session: Any  # onnxruntime.InferenceSession
    input_name: str
    input_hw: tuple[int, int]


def open_onnx_plugin(
    path: Path, labels: Sequence[str] | str | Path, *, kind: str, threads: int = 1
) -> OnnxPlugin:
    """Open ``path`` on the CPU with ``threads`` threads; ``labels`` is a list or a file with
    one label per line. The input must be (N, 3, H, W) with fixed H and W. Raises ModelError
    naming the file for anything missing or malformed."""
    import onnxruntime as ort

    if isinstance(labels, str | Path):
        label_path = Path(labels)
        if not label_path.is_file():
            raise ModelError(f"label file not found: {label_path}")
        labels = [s.strip() for s in label_path.read_text(encoding="utf-8").splitlines() if s.strip()]
    if not path.is_file():
        raise ModelError(f"{kind} model not found: {path}")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    try:
        session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    except Exception as exc:
        raise ModelError(f"cannot load the ONNX {kind} {path}: {exc}") from exc
    inp = session.get_inputs()[0]
    shape = inp.shape
    if len(shape) != 4 or not all(isinstance(v, int) for v in shape[2:]):
        raise ModelError(f"{path}: need a fixed (N, 3, H, W) input, got {shape}")
    return OnnxPlugin(tuple(labels), session, inp.name, (int(shape[2]), int(shape[3])))
