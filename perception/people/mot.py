"""CLEAR MOT metrics (Bernardin & Stiefelhagen, 2008) for people on the floor plane.

Per frame: each object's last correspondence is kept while still within ``threshold_m``
(as in py-motmetrics, also across frames where the object was missed); the rest are matched by minimum total distance (Hungarian) within the
threshold. A ground-truth object matched to a different hypothesis than the one it was last
matched to is an identity switch. MOTA = 1 - (misses + false positives + switches) / number
of ground-truth objects; MOTP = mean distance of the matches, in metres (lower is better).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

from .types import PeopleInputError


@dataclass(frozen=True, kw_only=True)
class MotSummary:
    """Totals over a sequence. ``motp_m`` is NaN when nothing was matched."""

    mota: float
    motp_m: float
    id_switches: int
    false_positives: int
    misses: int
    matches: int
    n_ground_truth: int
    n_frames: int

    def as_dict(self) -> dict[str, float | int]:
        return {
            "mota": self.mota,
            "motp_m": self.motp_m,
            "id_switches": self.id_switches,
            "false_positives": self.false_positives,
            "misses": self.misses,
            "matches": self.matches,
            "n_ground_truth": self.n_ground_truth,
            "n_frames": self.n_frames,
        }


def _as_xy(name: str, xy: npt.ArrayLike, n: int) -> npt.NDArray[np.float64]:
    raw = np.asarray(xy, dtype=np.float64)
    arr = raw.reshape(-1, 2) if n and raw.size == 2 * n else raw if n else np.zeros((0, 2))
    if arr.shape != (n, 2):
        raise PeopleInputError(f"{name} must be ({n}, 2) for {n} ids, got shape {raw.shape}")
    if not np.all(np.isfinite(arr)):
        raise PeopleInputError(f"{name} contains NaN or inf")
    return arr


class MotAccumulator:
    """Accumulate frames, then :meth:`summary`. Distances in metres on the floor plane."""

    def __init__(self, *, threshold_m: float = 0.5) -> None:
        if threshold_m <= 0:
            raise PeopleInputError(f"threshold_m must be positive, got {threshold_m}")
        self.threshold_m = threshold_m
        self._last_match: dict[int, int] = {}  # gt id -> hypothesis id it was last matched to
        self.misses = self.false_positives = self.id_switches = self.matches = 0
        self.n_ground_truth = self.n_frames = 0
        self.total_distance_m = 0.0

    def update(
        self,
        gt_ids: Sequence[int],
        gt_xy: npt.ArrayLike,
        hyp_ids: Sequence[int],
        hyp_xy: npt.ArrayLike,
        *,
        hyp_ignorable: Sequence[bool] | None = None,
    ) -> dict[int, int]:
        """Add one frame. ``hyp_ignorable[i]`` True: hypothesis i is not a false positive when
        unmatched (it lies in a don't-care region). Returns this frame's gt -> hyp matches."""
        gts = [int(g) for g in gt_ids]
        hyps = [int(h) for h in hyp_ids]
        if len(set(gts)) != len(gts) or len(set(hyps)) != len(hyps):
            raise PeopleInputError("ids within one frame must be unique")
        g = _as_xy("gt_xy", gt_xy, len(gts))
        h = _as_xy("hyp_xy", hyp_xy, len(hyps))
        ignorable = [False] * len(hyps) if hyp_ignorable is None else [bool(v) for v in hyp_ignorable]
        if len(ignorable) != len(hyps):
            raise PeopleInputError("hyp_ignorable must have one flag per hypothesis")
        d = (
            np.hypot(*(g[:, None, :] - h[None, :, :]).transpose(2, 0, 1))
            if gts and hyps
            else np.zeros((len(gts), len(hyps)))
        )
        gi = {gid: i for i, gid in enumerate(gts)}
        hi = {hid: j for j, hid in enumerate(hyps)}
        matches: dict[int, int] = {}
        used: set[int] = set()
        # Re-establish each object's last correspondence (even across frames it was missed),
        # as py-motmetrics does, so a gap in a track is a miss, not an identity switch.
        for gid in gts:
            hid = self._last_match.get(gid)
            if hid is not None and hid in hi and hid not in used and d[gi[gid], hi[hid]] <= self.threshold_m:
                matches[gid] = hid
                used.add(hid)
        free_g = [i for i, gid in enumerate(gts) if gid not in matches]
        free_h = [j for j, hid in enumerate(hyps) if hid not in used]
        if free_g and free_h:
            sub = d[np.ix_(free_g, free_h)]
            big = 1e6
            rows, cols = linear_sum_assignment(np.where(sub <= self.threshold_m, sub, big))
            for r, c in zip(rows, cols, strict=True):
                if sub[r, c] <= self.threshold_m:
                    gid, hid = gts[free_g[r]], hyps[free_h[c]]
                    if gid in self._last_match and self._last_match[gid] != hid:
                        self.id_switches += 1
                    matches[gid] = hid
        for gid, hid in matches.items():
            self.total_distance_m += float(d[gi[gid], hi[hid]])
            self._last_match[gid] = hid
        matched_h = set(matches.values())
        self.matches += len(matches)
        self.misses += len(gts) - len(matches)
        self.false_positives += sum(
            1 for j, hid in enumerate(hyps) if hid not in matched_h and not ignorable[j]
        )
        self.n_ground_truth += len(gts)
        self.n_frames += 1
        return matches

    def summary(self) -> MotSummary:
        n = self.n_ground_truth
        mota = 1.0 - (self.misses + self.false_positives + self.id_switches) / n if n else float("nan")
        motp = self.total_distance_m / self.matches if self.matches else float("nan")
        return MotSummary(
            mota=mota,
            motp_m=motp,
            id_switches=self.id_switches,
            false_positives=self.false_positives,
            misses=self.misses,
            matches=self.matches,
            n_ground_truth=n,
            n_frames=self.n_frames,
        )
