"""NLU on unseen HuRIC subcorpora: train on four of the five, test on the fifth, for each.

Three parsers in the same run: the CRF frame parser given each command's semantic map (HuRIC's
protocol: every command comes with one), the same trained models on the text alone, and the
keyword baseline (verb lexicon + preposition rules, no training). The packaged supplement joins
every training part (it holds no HuRIC sentence: tests/dialogue/nlu/test_heldout.py). c1/c2 are
the defaults, which leave-one-subcorpus-out on all of HuRIC also picks (`hri nlu train --tune`);
for the nested choice per fold run ``hri nlu eval --by-subcorpus --tune`` (slow).

    nice -n 15 .venv/bin/python benchmarks/nlu_heldout.py [--corpus DIR]

Writes benchmarks/results/nlu/heldout.json and heldout.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "nlu"


def _row(rep: Any) -> dict[str, Any]:
    return {
        "n": rep.n,
        "acc": round(rep.acc, 4),
        "agc_f1": round(rep.agc_f1, 4),
        "agc_head_f1": round(rep.agc_head_f1, 4),
        "exact": round(rep.exact, 4),
        "parse_ms": round(rep.parse_ms, 2),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", type=Path, default=ROOT.parent / "shared" / "data" / "huric" / "en")
    args = ap.parse_args()
    from dialogue.nlu.data import load_annotated
    from dialogue.nlu.evaluate import leave_one_group_out

    load_start = round(os.getloadavg()[0], 2)
    commands = load_annotated([args.corpus])
    t0 = time.perf_counter()
    with_map = leave_one_group_out(commands, progress=print)
    train_s = time.perf_counter() - t0
    # the same five models on the text alone (retrained: training is deterministic)
    text_only = leave_one_group_out(commands, use_map=False)
    keyword = leave_one_group_out(commands, baseline=True)
    parsers = {"crf+map": with_map, "crf text only": text_only, "keyword baseline": keyword}
    groups = sorted(with_map.groups)
    report = {
        "machine": {
            "cpus": os.cpu_count(),
            "load_avg_1min_at_start": load_start,
            "load_avg_1min_at_end": round(os.getloadavg()[0], 2),
            "python": platform.python_version(),
        },
        "protocol": "leave one HuRIC subcorpus out (train on 4 + supplement, test on the 5th)",
        "seconds": round(train_s, 1),
        "pooled": {k: _row(v) for k, v in parsers.items()},
        "per_subcorpus": {k: {g: _row(v.groups[g]) for g in groups} for k, v in parsers.items()},
        "ratio_over_keyword_baseline": {
            "acc": round(with_map.acc / keyword.acc, 3),
            "agc_f1": round(with_map.agc_f1 / keyword.agc_f1, 3),
        },
        "per_frame_crf+map": with_map.per_frame,
    }
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "heldout.json").write_text(json.dumps(report, indent=1) + "\n")
    md = [
        "# NLU on unseen HuRIC subcorpora",
        "",
        f"{len(commands)} HuRIC commands; each subcorpus tested by models trained on the other four plus the "
        f"packaged supplement. {os.cpu_count()} CPUs, 1-min load average {load_start} at the start, "
        f"{report['machine']['load_avg_1min_at_end']} at the end (shared machine).",
        "",
        "| subcorpus | n | " + " | ".join(f"{k} AcC | {k} AgC F1" for k in parsers) + " |",
        "|---|---|" + "---|---|" * len(parsers),
    ]
    for g in [*groups, "pooled"]:
        cells = []
        for v in parsers.values():
            r = v if g == "pooled" else v.groups[g]
            cells += [f"{r.acc:.3f}", f"{r.agc_f1:.3f}"]
        n = with_map.n if g == "pooled" else with_map.groups[g].n
        md.append(f"| {g} | {n} | " + " | ".join(cells) + " |")
    md += [
        "",
        f"CRF+map over the keyword baseline: AcC x{report['ratio_over_keyword_baseline']['acc']}, "
        f"AgC F1 x{report['ratio_over_keyword_baseline']['agc_f1']}. AgC on semantic heads (pooled): "
        f"{with_map.agc_head_f1:.3f}. Parse {with_map.parse_ms:.2f} ms per command (spaCy included).",
        "Targets: AcC >= 0.95 and AgC F1 >= 0.90 on unseen subcorpora.",
    ]
    (OUT / "heldout.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
