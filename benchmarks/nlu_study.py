"""NLU training-time changes on unseen HuRIC subcorpora, chosen by nested leave-one-subcorpus-out.

Each candidate training recipe (a :class:`~dialogue.nlu.training.TrainingConfig`: features,
CRF regularisation) is trained on every "all subcorpora but one" set (the outer splits) and on
every "all but two" set (the inner splits of each outer split: ten trainings serve all five
outer splits' inner leave-one-subcorpus-out). For each held-out subcorpus the recipe is chosen
by the pooled inner score (mean of AcC and AgC F1) on the other four subcorpora only; the
held-out subcorpus is never looked at. Scores are against the official HuRIC annotation, the
shipped model's decoding (its ``model.json`` "decoding") throughout. Every recipe's outer score is reported too,
for information: it is not what chooses.

The outer predictions of the shipped recipe (and of the nested choice) go through
:func:`dialogue.nlu.errors.analyse_errors`: every error classified (frame set, span boundary,
element type, missing, spurious) and checked against the training subcorpora's annotation
of the same thing (majority, minority, absent), with the ceiling that implies.

    nice -n 15 .venv/bin/python benchmarks/nlu_study.py [--corpus DIR] [--recipes a,b] [--folds 5]

Writes benchmarks/results/nlu/study.json and study.md (errors in errors.json / errors.md).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "nlu"


def recipes() -> dict[str, Any]:
    from dialogue.nlu.training import TrainingConfig

    return {
        "shipped": TrainingConfig(),
        "subtree": TrainingConfig(subtree_features=True),
        "shipped c1=0.02 c2=0.08": TrainingConfig(c1=0.02, c2=0.08),
        "subtree c1=0.02 c2=0.08": TrainingConfig(subtree_features=True, c1=0.02, c2=0.08),
        "normalised": TrainingConfig(normalise=True),
    }


def _pred_dict(res: Any) -> list[dict[str, Any]]:
    return [
        {
            "frame": f.frame,
            "lexical_unit": f.lexical_unit,
            "elements": [
                {"type": e.type, "text": e.text, "start": e.start, "end": e.end} for e in f.elements
            ],
        }
        for f in res.parsed
    ]


def _from_dict(text: str, frames: list[dict[str, Any]]) -> Any:
    """A ParseResult back from :func:`_pred_dict` (what scoring and the error analysis read)."""
    from dialogue.nlu.parser import ParsedElement, ParsedFrame, ParseResult

    parsed = tuple(
        ParsedFrame(
            f["frame"],
            f["lexical_unit"],
            tuple(ParsedElement(e["type"], e["text"], e["start"], e["end"], "") for e in f["elements"]),
            0.0,
        )
        for f in frames
    )
    return ParseResult(text, frames=tuple(f.to_command_frame() for f in parsed), parsed=parsed)


def _row(rep: Any) -> dict[str, Any]:
    """The study's scores of an evaluation Report (rounded as Report.to_dict rounds them)."""
    d = rep.to_dict()
    return {k: d[k] for k in ("n", "acc", "agc_f1", "exact")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", type=Path, default=ROOT.parent / "shared" / "data" / "huric" / "en")
    ap.add_argument("--recipes", default="", help="comma-separated recipe names (default: all)")
    ap.add_argument("--folds", type=int, default=5, help="also stratified k-fold per recipe (0: skip)")
    ap.add_argument("--dump", type=Path, default=None, help="also write the raw predictions here (JSON)")
    ap.add_argument(
        "--reuse",
        type=Path,
        default=None,
        help="predictions of an earlier --dump: its recipes are not retrained",
    )
    args = ap.parse_args()
    from dialogue.nlu import FrameParser
    from dialogue.nlu.data import load_annotated, supplement_commands
    from dialogue.nlu.evaluate import score, stratified_folds
    from dialogue.nlu.training import train_parser_on

    all_recipes = recipes()
    names = [n for n in args.recipes.split(",") if n] or list(all_recipes)
    load_start = round(os.getloadavg()[0], 2)
    t_start = time.perf_counter()
    commands = load_annotated([args.corpus])
    extra = supplement_commands()
    groups = sorted({c.group for c in commands})
    decoding = FrameParser.load().decoding  # the shipped model's parse-time options
    # preds[recipe][excluded groups][command index] -> ParseResult, for commands of excluded groups
    preds: dict[str, dict[frozenset[str], dict[int, Any]]] = {n: {} for n in names}
    kfold: dict[str, dict[int, Any]] = {n: {} for n in names}
    trainings = 0
    old: dict[str, Any] = json.loads(args.reuse.read_text()) if args.reuse else {}
    if old and "loso" not in old:  # the first format: LOSO predictions only
        old = {"loso": old, "kfold": {}}
    with tempfile.TemporaryDirectory(prefix="hri-nlu-study-") as tmp:
        for name in names:
            config = all_recipes[name]
            excluded_sets = [frozenset([g]) for g in groups] + [
                frozenset(p) for p in itertools.combinations(groups, 2)
            ]
            for ex in excluded_sets:
                kept = old.get("loso", {}).get(name, {}).get("+".join(sorted(ex)))
                if kept is not None:
                    preds[name][ex] = {int(i): _from_dict(commands[int(i)].text, f) for i, f in kept.items()}
                    continue
                train = [c for c in commands if c.group not in ex] + extra
                model = train_parser_on(train, Path(tmp) / "m", config=config)
                trainings += 1
                parser = FrameParser.load(model, decoding=decoding)
                preds[name][ex] = {
                    i: parser.parse(c.text, c.entities or None, memoised=True)
                    for i, c in enumerate(commands)
                    if c.group in ex
                }
                print(
                    f"{name}: trained without {sorted(ex)} ({time.perf_counter() - t_start:.0f} s)",
                    flush=True,
                )
            kept_k = old.get("kfold", {}).get(name)
            if args.folds and kept_k:
                kfold[name] = {int(i): _from_dict(commands[int(i)].text, f) for i, f in kept_k.items()}
            elif args.folds:
                for idx in stratified_folds(commands, args.folds, 0):
                    held = set(idx)
                    train = [c for i, c in enumerate(commands) if i not in held] + extra
                    parser = FrameParser.load(
                        train_parser_on(train, Path(tmp) / "m", config=config), decoding=decoding
                    )
                    trainings += 1
                    for i in idx:
                        kfold[name][i] = parser.parse(
                            commands[i].text, commands[i].entities or None, memoised=True
                        )
                print(f"{name}: {args.folds}-fold done ({time.perf_counter() - t_start:.0f} s)", flush=True)

    def outer_pairs(name: str, g: str) -> list[tuple[Any, Any]]:
        return [(commands[i], p) for i, p in sorted(preds[name][frozenset([g])].items())]

    def inner_fit(name: str, held: str) -> dict[str, float]:
        pairs = []
        for g in groups:
            if g != held:
                pairs += [
                    (commands[i], p)
                    for i, p in sorted(preds[name][frozenset([held, g])].items())
                    if commands[i].group == g
                ]
        rep = score(pairs)
        return {
            "acc": round(rep.acc, 4),
            "agc_f1": round(rep.agc_f1, 4),
            "fit": round((rep.acc + rep.agc_f1) / 2, 4),
        }

    per_recipe = {}
    for name in names:
        pairs = [pp for g in groups for pp in outer_pairs(name, g)]
        per_recipe[name] = {
            "loso_pooled": _row(score(pairs)),
            "loso_per_subcorpus": {g: _row(score(outer_pairs(name, g))) for g in groups},
            "inner": {g: inner_fit(name, g) for g in groups},
        }
        if args.folds:
            per_recipe[name][f"kfold{args.folds}_pooled"] = _row(
                score([(commands[i], p) for i, p in sorted(kfold[name].items())])
            )
    chosen = {}
    nested_pairs: list[tuple[Any, Any]] = []
    for g in groups:
        best = max(names, key=lambda n: (per_recipe[n]["inner"][g]["fit"], n == names[0]))
        chosen[g] = best
        nested_pairs += outer_pairs(best, g)
    nested = score(nested_pairs)
    report = {
        "machine": {
            "cpus": os.cpu_count(),
            "load_avg_1min_at_start": load_start,
            "load_avg_1min_at_end": round(os.getloadavg()[0], 2),
        },
        "protocol": "leave one HuRIC subcorpus out (train on 4 + supplement, test on the 5th); recipe chosen per "
        "held-out subcorpus by the pooled inner leave-one-subcorpus-out on the other four; decoding as shipped "
        "(the shipped model's options, which hri nlu train --tune-decoding chose on all five subcorpora: "
        "these scores are not nested for the decoding; benchmarks/nlu_heldout.py gives the nested ones)",
        "seconds": round(time.perf_counter() - t_start, 1),
        "trainings": trainings,
        "reused_from_earlier_run": sorted(old.get("loso", {})),
        "recipes": {n: {k: v for k, v in vars(all_recipes[n]).items()} for n in names},
        "per_recipe": per_recipe,
        "chosen": chosen,
        "nested_loso_pooled": _row(nested),
        "nested_loso_per_subcorpus": {
            g: _row(score([pp for pp in nested_pairs if pp[0].group == g])) for g in groups
        },
    }
    OUT.mkdir(parents=True, exist_ok=True)
    if args.dump:
        args.dump.write_text(
            json.dumps(
                {
                    "loso": {
                        n: {
                            "+".join(sorted(ex)): {str(i): _pred_dict(p) for i, p in d.items()}
                            for ex, d in preds[n].items()
                        }
                        for n in names
                    },
                    "kfold": {n: {str(i): _pred_dict(p) for i, p in kfold[n].items()} for n in names},
                }
            )
        )
    (OUT / "study.json").write_text(json.dumps(report, indent=1) + "\n")
    from dialogue.nlu.errors import analyse_errors

    train_groups = {g: [c for c in commands if c.group != g] for g in groups}
    base_pairs = [pp for g in groups for pp in outer_pairs(names[0], g)]
    errors = {
        names[0]: analyse_errors(base_pairs, train_groups),
        "nested choice": analyse_errors(nested_pairs, train_groups),
    }
    (OUT / "errors.json").write_text(json.dumps(errors, indent=1) + "\n")
    write_markdown(report, errors, names, groups)


def write_markdown(
    report: dict[str, Any], errors: dict[str, Any], names: Sequence[str], groups: Sequence[str]
) -> None:
    from dialogue.nlu.errors import format_errors

    m = report["machine"]
    md = [
        "# NLU training recipes on unseen HuRIC subcorpora (nested choice)",
        "",
        f"527 HuRIC commands, {report['trainings']} trainings, {report['seconds']:.0f} s. {m['cpus']} CPUs, 1-min load "
        f"average {m['load_avg_1min_at_start']} at the start, {m['load_avg_1min_at_end']} at the end (shared machine, nice -n 15).",
        *(
            [
                f"Predictions of {', '.join(report['reused_from_earlier_run'])} reused from an earlier run of this "
                "script (--reuse: same data, their training code unchanged; trained then at load 7.3 -> 3.3), not retrained.",
            ]
            if report.get("reused_from_earlier_run")
            else []
        ),
        "",
        report["protocol"] + ".",
        "",
        "| recipe | LOSO AcC | LOSO AgC F1 | LOSO exact | 5-fold AcC | 5-fold AgC F1 | inner fit per held-out subcorpus |",
        "|---|---|---|---|---|---|---|",
    ]
    for n in names:
        r = report["per_recipe"][n]
        lo, kf = r["loso_pooled"], r.get("kfold5_pooled", {})
        inner = ", ".join(f"{g} {r['inner'][g]['fit']:.3f}" for g in groups)
        md.append(
            f"| {n} | {lo['acc']:.3f} | {lo['agc_f1']:.3f} | {lo['exact']:.3f} | {kf.get('acc', float('nan')):.3f} | "
            f"{kf.get('agc_f1', float('nan')):.3f} | {inner} |"
        )
    ne = report["nested_loso_pooled"]
    md += [
        "",
        f"Nested choice (per held-out subcorpus: {', '.join(f'{g}: {c}' for g, c in report['chosen'].items())}): "
        f"LOSO AcC {ne['acc']:.3f}, AgC F1 {ne['agc_f1']:.3f}, exact {ne['exact']:.3f}. "
        f"Against '{names[0]}' in the same run: AcC x{ne['acc'] / report['per_recipe'][names[0]]['loso_pooled']['acc']:.3f}, "
        f"AgC F1 x{ne['agc_f1'] / report['per_recipe'][names[0]]['loso_pooled']['agc_f1']:.3f}. Targets: AcC >= 0.95, AgC F1 >= 0.90.",
        "",
    ]
    base = errors[names[0]]
    conv = {c: sum(row[c] for row in base["counts"].values()) for c in ("majority", "minority", "absent")}
    seen = base["ceiling_if_seen_fixed"]
    md += [
        f"Errors of '{names[0]}' (errors.md): {sum(conv.values())} events, {conv['absent']} whose held-out "
        f"convention no training subcorpus has, {conv['minority']} where it is the training minority, "
        f"{conv['majority']} where it is the majority (learnable). Even if every convention seen in training "
        f"were learnt, LOSO would reach AcC {seen['acc']:.3f}, AgC F1 {seen['agc_f1']:.3f}.",
        "",
    ]
    (OUT / "study.md").write_text("\n".join(md) + "\n")
    (OUT / "errors.md").write_text(format_errors(errors) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
