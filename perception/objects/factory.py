"""Build a segmentation method with its models from plain options (CLI, console, benchmark)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from .classify import (
    FeatureHeadClassifier,
    ImageNetRegionClassifier,
    LinearHead,
    OnnxClassifier,
    RegionClassifier,
)
from .detectors import Detector, GroundTruthBoxes, OnnxDetector, YoloV3Tiny
from .efficientnet import ModelError, load_efficientnet_lite0
from .labels import DATA, SemanticTable
from .segmentation import DetectorBoxes, Method, RegionGrowing, Segmenter, SlidingWindow, SupervoxelConvexity

SIM_HEAD = DATA / "sim_head.json.gz"
ClassifierKind = Literal["imagenet", "sim-head"]
DetectorKind = Literal["yolo", "ground-truth"]


@dataclass(frozen=True, kw_only=True)
class RecognitionOptions:
    """Which models a method uses.

    ``classifier``: "imagenet" (EfficientNet-Lite0's ImageNet head through the semantic
    table) or "sim-head" (EfficientNet features + the shipped head trained on simulator
    renders); ``classifier_onnx`` + ``classifier_labels`` plug in another ONNX classifier.
    ``detector``: "yolo" (YOLOv3-tiny COCO) or "ground-truth" (simulator oracle boxes);
    ``detector_onnx`` + ``detector_labels`` plug in a YOLOv8-layout ONNX detector.
    ``verify_boxes``: the detector method also classifies each box's crop with ``classifier``
    and drops boxes it confidently gives another class (segmentation.DetectorBoxes).
    ``relabel_boxes``: the detector method's boxes become class-agnostic proposals (YOLO
    objectness >= ``DetectorBoxesConfig.proposal_objectness``) that ``classifier`` names
    (``DetectorBoxesConfig.name_probability``, ``unsure``). Excludes ``verify_boxes``.
    """

    classifier: ClassifierKind = "sim-head"
    classifier_onnx: Path | None = None
    classifier_labels: Path | None = None
    head_path: Path | None = None
    cnn_input_px: int = 128
    detector: DetectorKind = "yolo"
    detector_onnx: Path | None = None
    detector_labels: Path | None = None
    yolo_input_px: int = 416  # 416x320 for 4:3; 608x448: same sim recall, 1.5x the time
    yolo_keep_aspect: bool = True
    models_dir: Path | None = None
    threads: int = 1
    verify_boxes: bool = False
    relabel_boxes: bool = False

    def __post_init__(self) -> None:
        if self.verify_boxes and self.relabel_boxes:
            raise ValueError(
                "verify_boxes and relabel_boxes exclude each other (relabelling names every box)"
            )
        if (self.classifier_onnx is None) != (self.classifier_labels is None):
            raise ValueError("classifier_onnx and classifier_labels go together")
        if (self.detector_onnx is None) != (self.detector_labels is None):
            raise ValueError("detector_onnx and detector_labels go together")


def build_classifier(opts: RecognitionOptions, table: SemanticTable) -> RegionClassifier:
    if opts.classifier_onnx is not None:
        assert opts.classifier_labels is not None
        return OnnxClassifier(opts.classifier_onnx, opts.classifier_labels, table, threads=opts.threads)
    onnx_path = None if opts.models_dir is None else opts.models_dir / "efficientnet_lite0.onnx"
    net = load_efficientnet_lite0(onnx_path, threads=opts.threads, input_size=opts.cnn_input_px)
    if opts.classifier == "imagenet":
        return ImageNetRegionClassifier(net, table)
    head = opts.head_path or SIM_HEAD
    if not Path(head).is_file():
        raise ModelError(f"classifier head {head} not found; train one with `hri map train-head --sim`")
    return FeatureHeadClassifier(net, LinearHead.load(head))


def build_detector(opts: RecognitionOptions) -> Detector:
    if opts.detector_onnx is not None:
        assert opts.detector_labels is not None
        return OnnxDetector(opts.detector_onnx, opts.detector_labels, threads=opts.threads)
    if opts.detector == "ground-truth":
        return GroundTruthBoxes()
    return YoloV3Tiny(input_size=opts.yolo_input_px, threads=opts.threads, keep_aspect=opts.yolo_keep_aspect)


def build_segmenter(
    method: Method, opts: RecognitionOptions | None = None, *, table: SemanticTable | None = None
) -> Segmenter:
    """The segmentation ``method`` with its models loaded (raises ModelError clearly)."""
    opts = opts or RecognitionOptions()
    table = table or SemanticTable.load()
    if method == "detector":
        verifier = build_classifier(opts, table) if opts.verify_boxes else None
        namer = build_classifier(opts, table) if opts.relabel_boxes else None
        return DetectorBoxes(build_detector(opts), table, verifier=verifier, namer=namer)
    if opts.verify_boxes or opts.relabel_boxes:
        raise ValueError(f"verify_boxes / relabel_boxes apply to the detector method, not {method!r}")
    classifier = build_classifier(opts, table)
    if method == "sliding":
        return SlidingWindow(classifier)
    if method == "rgs":
        return RegionGrowing(classifier)
    if method == "cpc":
        return SupervoxelConvexity(classifier)
    raise ValueError(f"unknown method {method!r}; choose sliding, detector, rgs or cpc")
