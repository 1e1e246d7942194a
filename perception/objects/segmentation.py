"""Four ways from an RGB-D frame to 3D object hypotheses (thesis chapter 4).

- :class:`SlidingWindow`: windows over the image at two scales, each classified by the CNN;
  windows of a class are merged by NMS and placed in 3D by their dominant depth cluster.
- :class:`DetectorBoxes`: a 2D detector's boxes, each turned into its dominant depth
  cluster after dropping horizontal supports (Fig. 4.3).
- :class:`RegionGrowing` (RGS, Fig. 4.4): RANSAC removes the large planes (floor, walls,
  table tops); the rest is grown into smooth regions by normals and curvature; each region's
  sub-image (bounding box plus padding) goes to the CNN.
- :class:`SupervoxelConvexity` (CPC/LCCP-like): the cloud is over-segmented into supervoxels
  that are merged across convex (or flat) boundaries; each segment is classified by the CNN.

All take an :class:`~robot_io.messages.RgbdFrame` and return
:class:`~perception.objects.types.ObjectHypothesis` in the world frame. A frame without
usable depth raises :class:`~perception.objects.cloud.FrameSkipped`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from robot_io.messages import RgbdFrame

from .classify import RegionClassifier, RegionLabel
from .cloud import FrameCloud, FrameSkipped, IntArray, crop, dominant_cluster, voxel_components
from .detectors import Detector, nms
from .labels import SemanticTable
from .types import Detection2D, ObjectHypothesis

Method = Literal["sliding", "detector", "rgs", "cpc"]
METHODS: tuple[Method, ...] = ("sliding", "detector", "rgs", "cpc")


class Segmenter(Protocol):
    name: str

    def segment(self, frame: RgbdFrame) -> list[ObjectHypothesis]: ...


def _hypotheses_from_segments(
    cloud: FrameCloud,
    segments: list[IntArray],
    classifier: RegionClassifier,
    method: str,
    *,
    max_extent_m: float,
) -> list[ObjectHypothesis]:
    """Classify each segment's padded sub-image; keep those the classifier names."""
    kept = []
    for seg in segments:
        ext = np.ptp(cloud.points_in_world[seg], axis=0)
        if float(ext.max()) <= max_extent_m:
            kept.append(seg)
    boxes = [cloud.box_of(seg) for seg in kept]
    labels = classifier.classify([crop(cloud.frame.rgb, b) for b in boxes])
    out = []
    for seg, box, lab in zip(kept, boxes, labels, strict=True):
        if lab.semantic_class is None:
            continue
        out.append(
            ObjectHypothesis.from_points(
                cloud.points_in_world[seg],
                semantic_class=lab.semantic_class,
                probability=lab.probability,
                label=lab.label,
                box=Detection2D(box.x0, box.y0, box.x1, box.y1, lab.label, lab.probability),
                stamp_s=cloud.frame.stamp_s,
                method=method,
            )
        )
    return out


@dataclass(frozen=True, kw_only=True)
class DetectorBoxesConfig:
    """min_score: detector score to keep a box. veto_probability: with a verifier, a box is
    dropped when the verifier gives its crop another map class with at least this probability.

    With a namer (relabelling): ``proposal_objectness`` is the detector's class-agnostic
    objectness a box needs to be a proposal (lower than ``min_score``: the classifier decides
    what it is); at most ``max_proposals`` per frame (highest objectness first), none wider
    than ``max_box_fraction`` of the image area; the namer's top class names the box when its
    probability is at least ``name_probability`` (a confident "background" drops it); below
    that the head is unsure and ``unsure`` decides: "drop", or "detector": keep the box
    under the detector's own label when it maps to a map class and scores ``min_score``."""

    min_score: float = 0.3
    voxel_m: float = 0.025
    min_points: int = 15
    veto_probability: float = 0.5
    proposal_objectness: float = 0.05
    max_proposals: int = 16
    max_box_fraction: float = 0.5
    name_probability: float = 0.9
    unsure: Literal["drop", "detector"] = "drop"

    def __post_init__(self) -> None:
        if not 0 <= self.min_score <= 1 or self.voxel_m <= 0 or self.min_points < 1:
            raise ValueError(f"bad DetectorBoxesConfig {self}")
        if not 0 < self.veto_probability <= 1:
            raise ValueError(f"veto_probability must be in (0, 1], got {self.veto_probability}")
        if (
            not 0 < self.proposal_objectness <= 1
            or self.max_proposals < 1
            or not 0 < self.max_box_fraction <= 1
        ):
            raise ValueError(f"bad proposal settings in {self}")
        if not 0 < self.name_probability <= 1 or self.unsure not in ("drop", "detector"):
            raise ValueError(f"bad naming settings in {self}")


@dataclass
class RelabelCounts:
    """What happened to the proposals, since start (relabelling mode)."""

    proposals: int = 0
    named: int = 0  # the namer's class, with p >= name_probability
    agreed: int = 0  # of those, the detector's own label maps to the same class
    background: int = 0  # the namer confidently said background: dropped
    unsure_kept: int = 0  # the namer unsure, kept under the detector's label
    unsure_dropped: int = 0


@dataclass(frozen=True)
class Naming:
    """What relabelling makes of one proposal: ``outcome`` and, unless it is dropped
    ("background", "unsure_dropped"), the map class, probability and label it is kept under."""

    outcome: Literal["named", "agreed", "background", "unsure_kept", "unsure_dropped"]
    semantic_class: str | None = None
    probability: float = 0.0
    label: str = ""


def name_proposal(
    det: Detection2D, lab: RegionLabel, config: DetectorBoxesConfig, class_of: Callable[[str], str | None]
) -> Naming:
    """The relabelling rule (DetectorBoxes' class docstring) for proposal ``det`` whose crop the
    namer labelled ``lab``; ``class_of`` maps a model label to a map class."""
    own = class_of(det.label) if det.score >= config.min_score else None
    # the namer's top class even where its own threshold said None (e.g. a head at p 0.45)
    named = lab.semantic_class or class_of(lab.label)
    if lab.probability >= config.name_probability:
        if named is None:  # confidently nothing the map knows
            return Naming("background")
        if own == named:
            return Naming("agreed", named, 1.0 - (1.0 - lab.probability) * (1.0 - det.score), lab.label)
        return Naming("named", named, lab.probability, lab.label)
    if config.unsure == "detector" and own is not None:
        return Naming("unsure_kept", own, det.score, det.label)
    return Naming("unsure_dropped")


class DetectorBoxes:
    """2D detector + dominant depth cluster per box; labels mapped by the semantic table
    (labels that already are map classes pass through, as the oracle's do).

    With a `verifier` (a region classifier that knows the map's classes, e.g. the sim head),
    each kept box's crop is classified too, and a box whose crop the verifier confidently gives
    another class is dropped: a COCO detector has no class for a soup can and calls it a cup;
    a classifier trained on the map's classes tells them apart.

    With a `namer` instead (relabelling), the detector only proposes where: its boxes are
    class-agnostic proposals gated by objectness (``propose`` when the detector has it, else
    its labelled detections), and the namer says what each box shows. The hypothesis's
    probability is the namer's; when the detector's own label maps to the same class, the two
    are combined as independent evidence, ``1 - (1 - p_namer)(1 - score)``. The detector's
    objectness is only a gate, not a factor: YOLO learnt objectness on COCO's 80 classes, so
    it is low exactly on the objects COCO lacks, the ones relabelling is for."""

    name = "detector"

    def __init__(
        self,
        detector: Detector,
        table: SemanticTable,
        config: DetectorBoxesConfig | None = None,
        *,
        verifier: RegionClassifier | None = None,
        namer: RegionClassifier | None = None,
    ) -> None:
        if verifier is not None and namer is not None:
            raise ValueError("a verifier or a namer, not both (the namer already decides every box's class)")
        self.detector, self.table, self.verifier, self.namer = detector, table, verifier, namer
        self.config = config or DetectorBoxesConfig()
        self.vetoed = 0  # boxes the verifier dropped, since start
        self.relabel_counts = RelabelCounts()

    def _class_of(self, label: str) -> str | None:
        if label in self.table.coco:
            return self.table.coco[label]
        if label in self.table.imagenet:
            return self.table.imagenet[label]
        return label if label in self.table.classes else None

    def _hypothesis(self, cloud: FrameCloud, det: Detection2D, cls: str, probability: float,
                    label: str) -> ObjectHypothesis | None:  # fmt: skip
        seg = dominant_cluster(
            cloud, cloud.in_box(det), det, voxel_m=self.config.voxel_m, min_points=self.config.min_points
        )
        if seg is None:
            return None
        return ObjectHypothesis.from_points(
            cloud.points_in_world[seg],
            semantic_class=cls,
            probability=probability,
            label=label,
            box=det,
            stamp_s=cloud.frame.stamp_s,
            method=self.name,
        )

    def proposals(self, frame: RgbdFrame) -> list[Detection2D]:
        """The boxes the namer classifies: class-agnostic proposals by objectness (or the
        detector's labelled boxes when it has no ``propose``), capped in number and size."""
        cfg = self.config
        propose = getattr(self.detector, "propose", None)
        boxes = (
            propose(frame, cfg.proposal_objectness) if propose is not None else self.detector.detect(frame)
        )
        h, w = frame.rgb.shape[:2]
        boxes = [b for b in boxes if b.area_px <= cfg.max_box_fraction * w * h]
        boxes.sort(key=lambda b: -(b.objectness if b.objectness is not None else b.score))
        return boxes[: cfg.max_proposals]

    def _relabel(self, frame: RgbdFrame, cloud: FrameCloud) -> list[ObjectHypothesis]:
        assert self.namer is not None
        cfg, n = self.config, self.relabel_counts
        boxes = self.proposals(frame)
        n.proposals += len(boxes)
        if not boxes:
            return []
        labels = self.namer.classify([crop(frame.rgb, b) for b in boxes])
        out = []
        for det, lab in zip(boxes, labels, strict=True):
            naming = name_proposal(det, lab, cfg, self._class_of)
            n.named += naming.outcome in ("named", "agreed")
            n.agreed += naming.outcome == "agreed"
            n.background += naming.outcome == "background"
            n.unsure_kept += naming.outcome == "unsure_kept"
            n.unsure_dropped += naming.outcome == "unsure_dropped"
            if naming.semantic_class is None:
                continue
            hyp = self._hypothesis(cloud, det, naming.semantic_class, naming.probability, naming.label)
            if hyp is not None:
                out.append(hyp)
        return out

    def segment(self, frame: RgbdFrame) -> list[ObjectHypothesis]:
        cloud = FrameCloud.of(frame)
        if self.namer is not None:
            return self._relabel(frame, cloud)
        out, boxes = [], []
        for det in self.detector.detect(frame):
            cls = self._class_of(det.label)
            if cls is None or det.score < self.config.min_score:
                continue
            hyp = self._hypothesis(cloud, det, cls, det.score, det.label)
            if hyp is None:
                continue
            out.append(hyp)
            boxes.append(det)
        if self.verifier is None or not out:
            return out
        labels = self.verifier.classify([crop(frame.rgb, box) for box in boxes])
        kept = []
        for hyp, lab in zip(out, labels, strict=True):
            other = lab.semantic_class is not None and lab.semantic_class != hyp.semantic_class
            if other and lab.probability >= self.config.veto_probability:
                self.vetoed += 1
                continue
            kept.append(hyp)
        return kept


@dataclass(frozen=True, kw_only=True)
class SlidingWindowConfig:
    window_fractions: tuple[float, ...] = (0.2, 0.35)  # window side / image height
    stride_fraction: float = 0.5
    min_valid_fraction: float = 0.3
    max_depth_m: float = 3.5
    nms_iou: float = 0.3

    def __post_init__(self) -> None:
        if not self.window_fractions or not all(0 < f <= 1 for f in self.window_fractions):
            raise ValueError(f"window_fractions must be in (0, 1], got {self.window_fractions}")
        if not 0 < self.stride_fraction <= 1:
            raise ValueError(f"stride_fraction must be in (0, 1], got {self.stride_fraction}")


class SlidingWindow:
    """CNN over sliding windows; a window's class and probability come from the classifier."""

    name = "sliding"

    def __init__(self, classifier: RegionClassifier, config: SlidingWindowConfig | None = None) -> None:
        self.classifier = classifier
        self.config = config or SlidingWindowConfig()

    def windows(self, frame: RgbdFrame) -> list[Detection2D]:
        """The windows worth classifying: enough valid depth nearer than ``max_depth_m``."""
        cfg = self.config
        h, w = frame.depth_m.shape
        d = np.nan_to_num(frame.depth_m, nan=0.0)
        ok = (d > 0) & (d <= cfg.max_depth_m)
        integral = np.pad(ok.astype(np.int32).cumsum(0).cumsum(1), ((1, 0), (1, 0)))
        out = []
        for frac in cfg.window_fractions:
            s = max(int(frac * h), 16)
            step = max(int(s * cfg.stride_fraction), 4)
            for y in range(0, max(h - s, 0) + 1, step):
                for x in range(0, max(w - s, 0) + 1, step):
                    n = integral[y + s, x + s] - integral[y, x + s] - integral[y + s, x] + integral[y, x]
                    if n >= cfg.min_valid_fraction * s * s:
                        out.append(Detection2D(float(x), float(y), float(x + s), float(y + s), "window", 1.0))
        return out

    def segment(self, frame: RgbdFrame) -> list[ObjectHypothesis]:
        cloud = FrameCloud.of(frame)
        wins = self.windows(frame)
        labels = self.classifier.classify([crop(frame.rgb, b, pad=0.0) for b in wins])
        dets = [
            Detection2D(b.x0, b.y0, b.x1, b.y1, lab.semantic_class, lab.probability)
            for b, lab in zip(wins, labels, strict=True)
            if lab.semantic_class is not None
        ]
        out = []
        for det in nms(dets, self.config.nms_iou):
            seg = dominant_cluster(cloud, cloud.in_box(det), det)
            if seg is not None:
                out.append(
                    ObjectHypothesis.from_points(
                        cloud.points_in_world[seg],
                        semantic_class=det.label,
                        probability=det.score,
                        label=det.label,
                        box=det,
                        stamp_s=frame.stamp_s,
                        method=self.name,
                    )
                )
        return out


def _o3d_cloud(
    points: npt.NDArray[np.float32], *, knn: int
) -> tuple[object, npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """open3d cloud with normals (oriented to the camera later) and curvature
    lambda_min / sum(lambda) from each point's covariance."""
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    pcd.estimate_covariances(o3d.geometry.KDTreeSearchParamKNN(knn))
    cov = np.asarray(pcd.covariances)
    evals, evecs = np.linalg.eigh(cov)
    normals = evecs[:, :, 0]
    curvature = evals[:, 0] / np.maximum(evals.sum(axis=1), 1e-12)
    return pcd, normals, curvature


def remove_planes(
    points: npt.NDArray[np.float32], *, distance_m: float, min_fraction: float, max_planes: int, seed: int
) -> npt.NDArray[np.bool_]:
    """Mask of points left after RANSAC removes up to ``max_planes`` planes of at least
    ``min_fraction`` of the cloud."""
    import open3d as o3d

    keep = np.ones(len(points), bool)
    n0 = len(points)
    o3d.utility.random.seed(seed)
    rng = np.random.default_rng(seed)
    for _ in range(max_planes):
        rest = np.flatnonzero(keep)
        if len(rest) < 0.05 * n0 or len(rest) < 50:
            break
        # RANSAC on a subsample, inliers then taken from every remaining point
        sample = rest if len(rest) <= 2000 else rng.choice(rest, 2000, replace=False)
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[sample].astype(np.float64)))
        plane, _ = pcd.segment_plane(distance_threshold=distance_m, ransac_n=3, num_iterations=100)
        a, b, c, d = (float(v) for v in plane)
        p = points[rest]
        inliers = rest[np.abs(p[:, 0] * a + p[:, 1] * b + p[:, 2] * c + d) <= distance_m]
        if len(inliers) < min_fraction * n0:
            break
        keep[inliers] = False
    return keep


@dataclass(frozen=True, kw_only=True)
class RegionGrowingConfig:
    step_px: int = 2  # use every step-th pixel in u and v
    plane_distance_m: float = 0.012
    plane_min_fraction: float = 0.06
    max_planes: int = 5
    knn: int = 12
    angle_deg: float = 25.0  # the sim's cylinders have 18 degree facets
    curvature_max: float = 0.05
    min_points: int = 25
    max_extent_m: float = 0.6
    seed: int = 0

    def __post_init__(self) -> None:
        if self.step_px < 1 or self.knn < 3 or not 0 < self.angle_deg < 90:
            raise ValueError(f"bad RegionGrowingConfig {self}")


class RegionGrowing:
    """RGS: RANSAC plane removal, region growing on normals/curvature, CNN per region."""

    name = "rgs"

    def __init__(self, classifier: RegionClassifier, config: RegionGrowingConfig | None = None) -> None:
        self.classifier = classifier
        self.config = config or RegionGrowingConfig()

    def regions(self, cloud: FrameCloud) -> list[IntArray]:
        """Point index sets (into ``cloud``) of the grown regions."""
        from scipy.spatial import cKDTree

        cfg = self.config
        keep = np.flatnonzero(
            remove_planes(cloud.points_in_world, distance_m=cfg.plane_distance_m, min_fraction=cfg.plane_min_fraction,
                           max_planes=cfg.max_planes, seed=cfg.seed)
        )  # fmt: skip
        if len(keep) < cfg.min_points:
            return []
        pts = cloud.points_in_world[keep]
        _, normals, curv = _o3d_cloud(pts, knn=cfg.knn)
        dist, nb = cKDTree(pts).query(pts, k=cfg.knn)
        spacing = float(np.median(dist[:, 1])) if cfg.knn > 1 else 0.01
        i = np.repeat(np.arange(len(pts)), cfg.knn - 1)
        j = nb[:, 1:].ravel()
        near = dist[:, 1:].ravel() < max(4 * spacing, 0.02)
        cos = np.abs(np.einsum("ij,ij->i", normals[i], normals[j]))
        smooth = np.minimum(curv[i], curv[j]) < cfg.curvature_max
        ok = near & smooth & (cos >= np.cos(np.radians(cfg.angle_deg)))
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        g = coo_matrix((np.ones(int(ok.sum()), np.int8), (i[ok], j[ok])), shape=(len(pts), len(pts)))
        _, lab = connected_components(g, directed=False)
        counts = np.bincount(lab)
        return [keep[lab == k] for k in np.flatnonzero(counts >= cfg.min_points)]

    def segment(self, frame: RgbdFrame) -> list[ObjectHypothesis]:
        cloud = FrameCloud.of(frame, step=self.config.step_px)
        return _hypotheses_from_segments(cloud, self.regions(cloud), self.classifier, self.name,
                                         max_extent_m=self.config.max_extent_m)  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class SupervoxelConfig:
    step_px: int = 2
    voxel_m: float = 0.015
    seed_m: float = 0.06
    knn: int = 10
    flat_deg: float = 12.0  # boundaries flatter than this always merge
    convex_tolerance: float = 0.05  # (n_i - n_j) . d_ij > -tolerance counts as convex
    min_points: int = 25
    max_extent_m: float = 0.6

    def __post_init__(self) -> None:
        if not 0 < self.voxel_m < self.seed_m or self.knn < 3:
            raise ValueError(f"bad SupervoxelConfig {self}")


class SupervoxelConvexity:
    """CPC/LCCP-like: supervoxels merged across convex boundaries, CNN per segment."""

    name = "cpc"

    def __init__(self, classifier: RegionClassifier, config: SupervoxelConfig | None = None) -> None:
        self.classifier = classifier
        self.config = config or SupervoxelConfig()

    def supervoxels(
        self, cloud: FrameCloud
    ) -> tuple[IntArray, npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(label per point, supervoxel centroids, unit normals facing the camera, point normals)."""
        from scipy.spatial import cKDTree

        cfg = self.config
        pts = cloud.points_in_world.astype(np.float64)
        _, normals, _ = _o3d_cloud(cloud.points_in_world, knn=cfg.knn)
        cam = cloud.frame.world_from_camera[:3, 3]
        flip = np.einsum("ij,ij->i", normals, cam - pts) < 0
        normals[flip] *= -1
        # seeds: one point per seed_m cell, nearest to the cell's centre
        cell = np.floor(pts / cfg.seed_m).astype(np.int64)
        _, first = np.unique(cell, axis=0, return_index=True)
        seeds = pts[first]
        seed_n = normals[first]
        lab = np.zeros(len(pts), np.int64)
        tree_k = min(6, len(seeds))
        for _ in range(2):  # two k-means-like rounds in space + normal
            d, nb = cKDTree(seeds).query(pts, k=tree_k)
            d = d.reshape(len(pts), -1)
            nb = nb.reshape(len(pts), -1)
            ndist = 1.0 - np.abs(np.einsum("ij,ikj->ik", normals, seed_n[nb]))
            cost = (d / cfg.seed_m) ** 2 + 4.0 * ndist
            lab = nb[np.arange(len(pts)), np.argmin(cost, axis=1)]
            _, lab = np.unique(lab, return_inverse=True)
            counts = np.bincount(lab).astype(np.float64)
            seeds = (
                np.stack([np.bincount(lab, weights=pts[:, k]) for k in range(3)], axis=1) / counts[:, None]
            )
            sn = np.stack([np.bincount(lab, weights=normals[:, k]) for k in range(3)], axis=1)
            seed_n = sn / np.maximum(np.linalg.norm(sn, axis=1, keepdims=True), 1e-9)
            tree_k = min(6, len(seeds))
        return lab, seeds, seed_n, normals

    def segments(self, cloud: FrameCloud) -> list[IntArray]:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        cfg = self.config
        lab, cent, nrm, _ = self.supervoxels(cloud)
        # adjacency: supervoxels whose points touch in the voxel grid
        comp = voxel_components(cloud.points_in_world, cfg.voxel_m)  # only merge within touching geometry
        from scipy.spatial import cKDTree

        pts = cloud.points_in_world
        d, nb = cKDTree(pts).query(pts, k=4)
        i = np.repeat(np.arange(len(pts)), 3)
        j = nb[:, 1:].ravel()
        touch = (d[:, 1:].ravel() < 2.5 * cfg.voxel_m) & (lab[i] != lab[j]) & (comp[i] == comp[j])
        pairs = np.unique(np.sort(np.stack([lab[i][touch], lab[j][touch]], axis=1), axis=1), axis=0)
        if len(pairs):
            a, b = pairs[:, 0], pairs[:, 1]
            dvec = cent[a] - cent[b]
            dvec /= np.maximum(np.linalg.norm(dvec, axis=1, keepdims=True), 1e-9)
            convex = np.einsum("ij,ij->i", nrm[a] - nrm[b], dvec) > -cfg.convex_tolerance
            flat = np.einsum("ij,ij->i", nrm[a], nrm[b]) >= np.cos(np.radians(cfg.flat_deg))
            merge = convex | flat
            a, b = a[merge], b[merge]
        else:
            a = b = np.zeros(0, np.int64)
        n = int(lab.max()) + 1
        g = coo_matrix((np.ones(len(a), np.int8), (a, b)), shape=(n, n))
        _, seg_of_sv = connected_components(g, directed=False)
        seg = seg_of_sv[lab]
        counts = np.bincount(seg)
        return [np.flatnonzero(seg == k) for k in np.flatnonzero(counts >= cfg.min_points)]

    def segment(self, frame: RgbdFrame) -> list[ObjectHypothesis]:
        cloud = FrameCloud.of(frame, step=self.config.step_px)
        return _hypotheses_from_segments(cloud, self.segments(cloud), self.classifier, self.name,
                                         max_extent_m=self.config.max_extent_m)  # fmt: skip


__all__ = [
    "METHODS",
    "DetectorBoxes",
    "FrameSkipped",
    "Method",
    "RegionGrowing",
    "Segmenter",
    "SlidingWindow",
    "SupervoxelConvexity",
]
