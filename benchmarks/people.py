"""People benchmark: time per laser scan for the whole pipeline (one core), laser detection
precision/recall on the held-out labelled bag, CLEAR MOT on the real raw bag and on the
simulator's walkers, each against a baseline detector in the same run.

Baseline: a distance-threshold leg detector (clusters 3+ returns and 5-25 cm wide are legs,
paired within 0.6 m) feeding the same tracker. Variants of ours: the shipped forest as
configured (``forest``) and with weak-leg pairing (``forest+pairs``, pair_min_probability 0.15).

    python benchmarks/people.py [--quick]

Writes benchmarks/results/people/people.json and people.md.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from perception.people import LegDetector, LegDetectorConfig, PeoplePipeline, PersonDetection
from perception.people.laser_clusters import segment_scan
from robot_io.messages import LaserScan

OUT = Path(__file__).resolve().parent / "results" / "people"


class WidthLegDetector:
    """The baseline: legs are clusters of 3+ returns 5-25 cm wide, paired within 0.6 m."""

    def detect(self, scan: LaserScan) -> list[PersonDetection]:
        from perception.people import pair_legs

        legs = []
        for c in segment_scan(scan):
            width = float(np.hypot(*(c.points[-1] - c.points[0])))
            if 0.05 <= width <= 0.25 and float(np.hypot(*c.centroid)) <= 8.0:
                legs.append(c.centroid)
        xy = np.array(legs).reshape(-1, 2)
        rot, trans = scan.world_from_laser[:3, :3], scan.world_from_laser[:3, 3]
        out = []
        for group in pair_legs(xy):
            centre = xy[list(group)].mean(axis=0)
            p = rot @ np.array([centre[0], centre[1], 0.0]) + trans
            out.append(PersonDetection(stamp_s=scan.stamp_s, x_m=float(p[0]), y_m=float(p[1]),
                                       confidence=0.8 if len(group) == 2 else 0.5))  # fmt: skip
        return out


def _detectors() -> dict[str, Any]:
    return {
        "baseline": WidthLegDetector(),
        "forest": LegDetector.load(),
        "forest+pairs": LegDetector.load(config=LegDetectorConfig(pair_min_probability=0.15)),
    }


def time_per_scan(scans: list[LaserScan], detector: Any) -> dict[str, float]:
    """Whole pipeline (detector + static map + fusion + tracker) per scan, milliseconds."""
    pipeline = PeoplePipeline(scan_detectors=[detector])
    times = []
    for scan in scans:
        start = time.perf_counter()
        pipeline.step(scan.stamp_s, scan=scan)
        times.append((time.perf_counter() - start) * 1000.0)
    return {"mean_ms": float(np.mean(times)), "p95_ms": float(np.percentile(times, 95)), "n": len(times)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="30 s of simulation instead of 120 s")
    args = parser.parse_args()
    from console.commands.people import evaluate_sim
    from perception.people.bags import read_scans
    from perception.people.laser_eval import empty_room_people_per_scan, evaluate_detection, evaluate_tracking
    from perception.people.laser_training import default_data_dir

    data = default_data_dir()
    held_out = data / "positive_4_extracted.bag"
    raw = data / "positive_4.bag"
    real_scans = [s for _, s in read_scans(raw)][:300]
    sim_s = 30.0 if args.quick else 120.0
    report: dict[str, Any] = {
        "machine": f"{platform.machine()} {platform.processor() or ''} python {platform.python_version()}".strip(),
        "load_avg": os.getloadavg()[0],
        "data": {
            "held_out": held_out.name,
            "raw": raw.name,
            "empty_room": "negative_2.bag /rear_scan",
            "sim": f"seed 0, 4 walkers, {sim_s:.0f} s",
        },
        "detectors": {},
    }
    for name, det in _detectors().items():
        t0 = time.perf_counter()
        d = evaluate_detection(det, [held_out])
        entry = {
            "time_per_scan_real": time_per_scan(real_scans, det),
            "detection": {k: d[k] for k in ("precision", "recall", "n", "tp", "fp")},
            "empty_room_people_per_scan": empty_room_people_per_scan(
                det, data / "negative_2.bag", ["/rear_scan"]
            )["people_per_scan"],
            "mot_real": evaluate_tracking(det, raw, held_out).as_dict(),
            "mot_sim": evaluate_sim(seed=0, people=4, duration_s=sim_s, detector=det),
        }
        entry["seconds"] = time.perf_counter() - t0
        report["detectors"][name] = entry
        print(name, json.dumps({k: v for k, v in entry.items() if k != "mot_sim"})[:300], flush=True)
    # The tracker and far-pair settings were chosen on sim seeds 1 and 2; seed 0 (above) was not
    # looked at while choosing. Report the tuning seeds too, for the shipped detector.
    report["sim_tuning_seeds"] = {
        str(seed): evaluate_sim(seed=seed, people=4, duration_s=sim_s, detector=LegDetector.load())
        for seed in (1, 2)
    }
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "people.json").write_text(json.dumps(report, indent=1))
    md = render_markdown(report)
    (OUT / "people.md").write_text(md)
    print(md)


def render_markdown(report: dict[str, Any]) -> str:
    """The results table; ratios are against the baseline of the same run."""
    base = report["detectors"]["baseline"]
    rows = [
        "| detector | ms/scan mean, p95 (x baseline) | P | R | empty-room people/scan (x baseline) "
        "| MOTA real | switches real | MOTA sim (- baseline) | MOTP sim m | switches / crossings sim "
        "| sim switches near another walker / after >2 s unseen / other |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, e in report["detectors"].items():
        ms, det, mr, sim = e["time_per_scan_real"], e["detection"], e["mot_real"], e["mot_sim"]
        kinds = sim.get("id_switches_by_kind", {})
        t_ratio = ms["mean_ms"] / base["time_per_scan_real"]["mean_ms"]
        fp_ratio = e["empty_room_people_per_scan"] / max(base["empty_room_people_per_scan"], 1e-9)
        rows.append(
            f"| {name} | {ms['mean_ms']:.1f}, {ms['p95_ms']:.1f} ({t_ratio:.2f}x) | {det['precision']:.3f} "
            f"| {det['recall']:.3f} | {e['empty_room_people_per_scan']:.2f} ({fp_ratio:.2f}x) | {mr['mota']:.3f} "
            f"| {mr['id_switches']} | {sim['mota']:.3f} ({sim['mota'] - base['mot_sim']['mota']:+.3f}) "
            f"| {sim['motp_m']:.3f} | {sim['id_switches']} / {sim['crossings']} "
            f"| {kinds.get('near_another_person', '-')} / {kinds.get('after_2s_unmatched', '-')} / {kinds.get('other', '-')} |"
        )
    d = report["data"]
    tuning = [
        f"seed {seed}: MOTA {r['mota']:.3f}, {r['id_switches']} switches / {r['crossings']} crossings "
        f"({r['id_switches_by_kind']['near_another_person']} near another walker)"
        for seed, r in report.get("sim_tuning_seeds", {}).items()
    ]
    return "\n".join(
        [
            "# People benchmark",
            "",
            f"Machine: {report['machine']}, load average {report['load_avg']:.1f} (shared by several "
            "engineers; times are upper bounds). One BLAS/OpenMP thread.",
            f"Data: held-out {d['held_out']} (P/R in the labelled arc, a person found within 0.3 m), raw "
            f"{d['raw']} (CLEAR MOT; its first 300 scans timed through the whole pipeline), {d['empty_room']} "
            f"(every person reported is false), simulator {d['sim']} (robot still in a corner).",
            "Targets: P and R >= 0.85, MOTA sim >= 0.8 with <= 1 switch per crossing, < 30 ms per scan.",
            "The shipped forest's threshold was chosen on positive_1..3 only (leave-one-bag-out); positive_4 "
            "and negative_2 /rear_scan were never used for training or choosing. Switch kinds are a "
            "diagnostic (MOTA counts all): a walker who leaves the room and comes back gets a new track.",
            "",
            *rows,
            "",
            *(
                ["Sim seeds the tracker settings were chosen on (shipped forest): " + "; ".join(tuning) + "."]
                if tuning
                else []
            ),
            "",
        ]
    )


if __name__ == "__main__":
    main()
