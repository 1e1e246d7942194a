"""What command labels buy in a new home: the parser on an unseen HuRIC subcorpus, before and
after an operator labels a few of its commands in the console.

Per subcorpus S and seed: S is split at random into a test half and a label pool. The
baseline model is trained on the other four subcorpora plus the packaged supplement, as in
benchmarks/nlu_heldout.py, with the default decoding options (nothing tuned). Then k commands
of the pool are labelled the way the console labels them, and a model is trained with them
too. A label is the command's gold CFR line, stored through console.annotations
(AnnotationStore.add). Its spans are found in the sentence, its lexical units are lent by the
baseline parser's same-named frames or taken to be the nearest verb, and its semantic heads
come from spaCy: HuRIC's token-exact annotation is not used. "gold k" trains on the same k
commands with HuRIC's own annotation, to show what the CFR-only labels lose. Every model is
scored on the same test half, so the ratios to the baseline are paired.

    nice -n 15 .venv/bin/python benchmarks/nlu_adaptation.py [--corpus DIR] [--seeds 3] [--ks 10,20,40]

Writes benchmarks/results/nlu/adaptation.json and adaptation.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "nlu"


def _labelled(commands: list[Any], parser: Any) -> list[Any]:
    """The commands as the console stores them when an operator enters their CFR lines."""
    from console.annotations import AnnotationStore

    out = []
    with AnnotationStore(":memory:") as store:
        for cmd in commands:
            parsed = parser.parse(cmd.text, list(cmd.entities)).frames
            label = store.add(
                cmd.text, cmd.command_frames(), parsed=parsed, source="benchmark", entities=cmd.entities
            )
            out.append(label.command)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--corpus", type=Path, default=ROOT.parent / "shared" / "data" / "huric" / "en")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--ks", default="10,20,40", help="how many labelled commands, comma-separated")
    ap.add_argument("--gold-k", type=int, default=20, help="also train on this many with HuRIC's annotation")
    args = ap.parse_args()
    ks = [int(k) for k in args.ks.split(",")]

    from dialogue.nlu.data import load_annotated, supplement_commands
    from dialogue.nlu.evaluate import evaluate_parser, score
    from dialogue.nlu.parser import FrameParser
    from dialogue.nlu.training import train_parser_on

    commands = load_annotated([args.corpus])
    extra = supplement_commands()
    groups: dict[str, list[Any]] = defaultdict(list)
    for c in commands:
        groups[c.group].append(c)
    variants = ["baseline"] + [f"labels {k}" for k in ks] + [f"gold {args.gold_k}"]
    pairs: dict[tuple[str, int], list[Any]] = defaultdict(list)  # (variant, seed) -> (gold, parse)
    per_group: dict[str, dict[str, list[dict[str, float]]]] = defaultdict(lambda: defaultdict(list))
    started = time.monotonic()
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="hri-adapt-") as tmp:
        for name in sorted(groups):
            others = [c for c in commands if c.group != name] + extra
            for seed in range(args.seeds):
                held = list(groups[name])
                random.Random(f"{name}-{seed}").shuffle(held)
                test, pool = held[: len(held) // 2], held[len(held) // 2 :]
                base_dir = train_parser_on(others, Path(tmp) / f"{name}-{seed}-base", seed=0)
                base = FrameParser.load(base_dir)
                labelled_pool = _labelled(pool, base)
                trainings = {"baseline": None}
                trainings.update({f"labels {k}": labelled_pool[:k] for k in ks})
                trainings[f"gold {args.gold_k}"] = pool[: args.gold_k]
                for variant, added in trainings.items():
                    if added is None:
                        parser = base
                    else:
                        model = train_parser_on(
                            others + added, Path(tmp) / f"{name}-{seed}-{variant}", seed=0
                        )
                        parser = FrameParser.load(model)
                    rep = evaluate_parser(parser, test, use_map=True)
                    pairs[(variant, seed)].extend(zip(test, rep.predictions, strict=True))
                    per_group[name][variant].append(
                        {"acc": rep.acc, "agc_f1": rep.agc_f1, "n_added": len(added or ())}
                    )
                    print(
                        f"{name} seed {seed} {variant}: test {len(test)} AcC {rep.acc:.3f} AgC F1 {rep.agc_f1:.3f}",
                        flush=True,
                    )

    def mean(xs: list[float]) -> float:
        return round(sum(xs) / len(xs), 4)

    pooled: dict[str, dict[str, float]] = {}
    for variant in variants:
        reps = [score(pairs[(variant, seed)]) for seed in range(args.seeds)]
        pooled[variant] = {
            "acc": mean([r.acc for r in reps]),
            "agc_f1": mean([r.agc_f1 for r in reps]),
            "exact": mean([r.exact for r in reps]),
            "n_test": len(pairs[(variant, 0)]),
        }
    for variant in variants:
        pooled[variant]["acc_ratio"] = round(pooled[variant]["acc"] / pooled["baseline"]["acc"], 4)
        pooled[variant]["agc_f1_ratio"] = round(pooled[variant]["agc_f1"] / pooled["baseline"]["agc_f1"], 4)
    report = {
        "machine": {
            "cpus": os.cpu_count(),
            "load_avg_1min_at_start": round(load_start, 2),
            "load_avg_1min_at_end": round(os.getloadavg()[0], 2),
            "python": platform.python_version(),
        },
        "protocol": __doc__.split("\n\n")[1].replace("\n", " "),
        "seeds": args.seeds,
        "seconds": round(time.monotonic() - started, 1),
        "pooled": pooled,
        "per_subcorpus": {
            g: {v: {"acc": mean([r["acc"] for r in rs]), "agc_f1": mean([r["agc_f1"] for r in rs]),
                    "n_added": rs[0]["n_added"]} for v, rs in vs.items()}
            for g, vs in sorted(per_group.items())
        },
    }  # fmt: skip
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "adaptation.json").write_text(json.dumps(report, indent=1) + "\n")
    lines = [
        "# Command labels in a new home: an unseen HuRIC subcorpus before and after labelling some of it",
        "",
        f"527 HuRIC commands; per subcorpus and seed ({args.seeds} seeds), a random half is the test "
        "set and labels come from the other half. Baseline: trained on the other four subcorpora + "
        "supplement. 'labels k': plus k commands labelled as the console labels them (CFR line only); "
        f"'gold k': plus the same k with HuRIC's own annotation. Default decoding. {report['seconds']:.0f} s, "
        f"2 CPUs, load {report['machine']['load_avg_1min_at_start']} -> {report['machine']['load_avg_1min_at_end']}.",
        "",
        "| variant | commands added per subcorpus | AcC | AgC F1 | exact | AcC / baseline | AgC F1 / baseline |",
        "|---|---|---|---|---|---|---|",
    ]
    for variant in variants:
        p = pooled[variant]
        added = "0" if variant == "baseline" else variant.split()[-1]
        lines.append(
            f"| {variant} | {added} | {p['acc']:.3f} | {p['agc_f1']:.3f} | {p['exact']:.3f} | "
            f"x{p['acc_ratio']:.3f} | x{p['agc_f1_ratio']:.3f} |"
        )
    lines += ["", "Per subcorpus (mean over seeds), AcC / AgC F1:", ""]
    lines.append("| subcorpus | " + " | ".join(variants) + " |")
    lines.append("|---|" + "---|" * len(variants))
    for g, vs in report["per_subcorpus"].items():
        cells = [
            f"{vs[v]['acc']:.3f} / {vs[v]['agc_f1']:.3f}"
            + (f" (+{vs[v]['n_added']})" if vs[v]["n_added"] else "")
            for v in variants
        ]
        lines.append(f"| {g} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(
        f"Scores pooled over the five test halves ({pooled['baseline']['n_test']} commands), mean over seeds."
    )
    (OUT / "adaptation.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
