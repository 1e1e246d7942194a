"""Choose how the lifelong map treats misses under the relabelling detector method, on the
selection tour (benchmarks/semantic_map_relabel_select.py: no viewpoint shared with
``hri map eval``'s tour) and with other objects moved than the eval's moved scenario.

A miss (an object in view, not detected) counts only when the object's projected box is at
least ``min_miss_size_fraction`` of the image height: a detector cannot be blamed for what it
never finds at that size. The default, 0.1, was set for YOLO's own labels, which miss small
objects; the relabelled boxes find a mug at 15 px (6% of 240), so at 0.1 the map never
hears that a mug has left a spot it sees from a metre away. This study tours the selection
views, moves three objects, tours again, and scores for every setting: the first map
(precision, recall) and the moved scenario (precision, recall, objects whose old spot fell
below 0.5 while the best candidate is at the new one). Choice: most adapted, then first-map
recall, then moved-scenario precision, then the larger (more conservative) fraction.

    python benchmarks/semantic_map_miss_select.py [--out benchmarks/results/semantic_map]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT.parent))
sys.path.insert(0, str(ROOT))
import semantic_map_relabel_select as relabel  # noqa: E402  (benchmarks/ is not a package)

OUT = ROOT / "results" / "semantic_map"
#: objects moved here; the eval moves the mug, the water bottle and the book elsewhere
MOVES = (
    ("coffee mug", "kitchen counter"),
    ("tomato soup can", "dining table"),
    ("banana", "dining table"),
)
SIZE_FRACTIONS = (0.03, 0.05, 0.07, 0.1)
MISS_FACTORS = (0.6, 0.4, 0.25)
#: the relabelling setting the eval uses (relabel_selection.md's choice)
SETTING = {"objectness": 0.05, "name_p": 0.9, "unsure": "drop"}


def run(out: Path) -> dict[str, Any]:
    from perception.semantic_map import MapConfig, SemanticMap
    from perception.semantic_map.sim_eval import move_objects, moved_scores, score_map

    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    frames1, rows1, sim = relabel.collect()
    first_truth = sim.objects()
    before = {o.name: o.box.center_m for o in first_truth}
    moved = move_objects(sim, MOVES)
    frames2, rows2, _ = relabel.collect(sim=sim)
    results = []
    for frac in SIZE_FRACTIONS:
        for factor in MISS_FACTORS:
            smap = SemanticMap(MapConfig(miss_on_odds=True, miss_factor=factor, min_miss_size_fraction=frac))
            relabel.replay(smap, frames1, rows1, **SETTING)
            first = score_map(smap, first_truth)
            relabel.replay(smap, frames2, rows2, **SETTING)
            second = score_map(smap, sim.objects())
            adapt = moved_scores(smap, sim.objects(), moved, before)
            results.append({
                "min_miss_size_fraction": frac, "miss_factor": factor,
                "first": {k: first[k] for k in ("precision", "recall", "centroid_error_m")},
                "moved": {k: second[k] for k in ("precision", "recall")} | {"adapted": adapt["adapted"]},
                "objects": adapt["objects"],
            })  # fmt: skip
    best = max(results, key=lambda r: (r["moved"]["adapted"], round(r["first"]["recall"], 3),
                                       round(r["moved"]["precision"], 3), r["min_miss_size_fraction"],
                                       r["miss_factor"]))  # fmt: skip
    doc = {"frames": [len(frames1), len(frames2)], "moved": moved, "setting": SETTING, "results": results,
           "chosen": best, "wall_s": time.perf_counter() - t0, "load_1min": [load0, os.getloadavg()[0]]}  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    (out / "miss_selection.json").write_text(json.dumps(doc, indent=1))
    lines = [
        "# Misses under relabelling, chosen on the selection tour (not the eval tour)", "",
        f"{len(frames1)} + {len(frames2)} frames; moved {', '.join(moved)}; 1-min load {load0:.1f} -> "
        f"{os.getloadavg()[0]:.1f}. Misses lower the odds by the factor. Choice: most adapted, then first-map "
        "recall, then moved precision, then the larger fraction and factor.", "",
        "| min miss size (image height) | miss factor | first map P | R | moved P | R | adapted |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]  # fmt: skip
    for r in results:
        mark = " **(chosen)**" if r is best else ""
        f, m = r["first"], r["moved"]
        lines.append(f"| {r['min_miss_size_fraction']}{mark} | {r['miss_factor']} | {f['precision']:.3f} | "
                     f"{f['recall']:.3f} | {m['precision']:.3f} | {m['recall']:.3f} | {m['adapted']} / {len(moved)} |")  # fmt: skip
    (out / "miss_selection.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return doc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=OUT)
    run(ap.parse_args().out)


if __name__ == "__main__":
    main()
