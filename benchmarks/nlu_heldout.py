"""NLU on unseen HuRIC subcorpora: train on four of the five, test on the fifth, for each.

Per held-out subcorpus, one CRF model is trained on the other four plus the packaged supplement
(it holds no HuRIC sentence: tests/dialogue/nlu/test_heldout.py). Its parse-time options
(dialogue.nlu.parser.DecodingOptions: span cutting, joint frame/element decoding weights) are
chosen by an inner leave-one-subcorpus-out on those four subcorpora only (nested: the held-out
subcorpus is never looked at), as ``hri nlu train --tune`` chooses them for the shipped model.
The same model is also scored with the default options (the previous protocol) and on the text
alone, and the keyword baseline (verb lexicon + preposition rules, no training) in the same run.

Parse time: the shipped model on the 527 commands, spaCy's pipeline as it ships ("before") and
with the speed-ups of dialogue.nlu.analysis ("after": memoised attribute ruler, lean LayerNorm;
the same output), alternating per command in the same process;
median over commands of each command's median over the repetitions, in wall time and in the
thread's CPU time (steadier on a shared machine).

    nice -n 15 .venv/bin/python benchmarks/nlu_heldout.py [--corpus DIR] [--reps N] [--timing-only] [--folds K]

Writes benchmarks/results/nlu/heldout.json and heldout.md (kfold<K>.*, parse_time.*).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "nlu"


def _row(rep: Any) -> dict[str, Any]:
    """The benchmark's scores of an evaluation Report (rounded as Report.to_dict rounds them)."""
    d = rep.to_dict()
    return {k: d[k] for k in ("n", "acc", "agc_f1", "agc_head_f1", "exact")}


def machine_probe_ms() -> float:
    """CPU ms of a fixed pure-Python loop (10^6 additions), median of 5: how fast this machine
    is right now, so parse times of different days can be compared (they have differed 2x)."""
    runs = []
    for _ in range(5):
        c0 = time.process_time()
        total = 0
        for i in range(1_000_000):
            total += i
        runs.append((time.process_time() - c0) * 1000)
    return round(statistics.median(runs), 1)


def parse_timing(commands: list[Any], reps: int) -> dict[str, Any]:
    """Shipped model, per command: spaCy as it ships vs with the speed-ups of dialogue.nlu.analysis."""
    from dialogue.nlu import FrameParser

    probe_start = machine_probe_ms()
    parser = FrameParser.load()
    texts = [c.text for c in commands]
    same = 0
    first: dict[bool, list[float]] = {False: [], True: []}  # first sight: the ruler's memo is cold
    for t in texts:
        parser.plain_spacy = True
        c0 = time.process_time()
        a = parser.parse(t).to_dict()
        first[False].append(time.process_time() - c0)
        parser.plain_spacy = False
        c0 = time.process_time()
        same += a == parser.parse(t).to_dict()
        first[True].append(time.process_time() - c0)
    # wall time, and the process's CPU time (steadier on a shared machine: waiting for a core
    # is not counted; all threads are, so a BLAS that spun up threads would show)
    wall: dict[bool, list[list[float]]] = {False: [[] for _ in texts], True: [[] for _ in texts]}
    cpu: dict[bool, list[list[float]]] = {False: [[] for _ in texts], True: [[] for _ in texts]}
    for _ in range(reps):
        for k, t in enumerate(texts):
            for fast in (False, True):
                parser.plain_spacy = not fast
                c0, t0 = time.process_time(), time.perf_counter()
                parser.parse(t)
                wall[fast][k].append(time.perf_counter() - t0)
                cpu[fast][k].append(time.process_time() - c0)
    out: dict[str, Any] = {
        "commands": len(texts),
        "repetitions": reps,
        "identical_output": same,
        "machine_probe_ms": {"at_start": probe_start, "at_end": machine_probe_ms()},
    }
    for fast, name in ((False, "before"), (True, "after")):
        per_command = [statistics.median(x) * 1000 for x in wall[fast]]
        per_command_cpu = [statistics.median(x) * 1000 for x in cpu[fast]]
        out[name] = {
            "median_ms": round(statistics.median(per_command), 3),
            "mean_ms": round(statistics.mean(per_command), 3),
            "cpu_median_ms": round(statistics.median(per_command_cpu), 3),
            "cpu_mean_ms": round(statistics.mean(per_command_cpu), 3),
            "first_pass_cpu_mean_ms": round(1000 * statistics.mean(first[fast]), 3),
        }
    out["ratio_after_over_before"] = round(out["after"]["median_ms"] / out["before"]["median_ms"], 3)
    out["cpu_ratio_after_over_before"] = round(
        out["after"]["cpu_median_ms"] / out["before"]["cpu_median_ms"], 3
    )
    return out


def held_out(commands: list[Any], progress: Any, folds: int = 0) -> dict[str, Any]:
    """Leave one subcorpus out (or, with `folds`, stratified k-fold): per split, the decoding
    chosen by leave-one-subcorpus-out inside the training part, then the split's model scored."""
    from dialogue.nlu import FrameParser
    from dialogue.nlu.baseline import KeywordParser
    from dialogue.nlu.data import supplement_commands
    from dialogue.nlu.evaluate import (
        DECODING_GRID,
        bootstrap_interval,
        evaluate_parser,
        score,
        select_config_and_decoding,
        stratified_folds,
    )
    from dialogue.nlu.training import TrainingConfig, train_parser_on

    extra = supplement_commands()
    if folds:
        splits = {f"fold{k + 1}": set(idx) for k, idx in enumerate(stratified_folds(commands, folds, 0))}
    else:
        splits = {
            g: {i for i, c in enumerate(commands) if c.group == g}
            for g in sorted({c.group for c in commands})
        }
    names = ("crf+map nested", "crf+map default decoding", "crf text only nested", "keyword baseline")
    pairs: dict[str, list[Any]] = {k: [] for k in names}
    per_group: dict[str, dict[str, Any]] = {k: {} for k in names}
    chosen = {}
    with tempfile.TemporaryDirectory(prefix="hri-nlu-bench-") as tmp:
        for g, held in splits.items():
            inner = [c for i, c in enumerate(commands) if i not in held]
            test = [c for i, c in enumerate(commands) if i in held]
            config, decoding, table = select_config_and_decoding(
                inner, (TrainingConfig(),), decodings=DECODING_GRID, extra=extra
            )
            chosen[g] = {"decoding": decoding.to_dict(), "inner": table}
            model = train_parser_on(inner + extra, Path(tmp) / g, config=config)
            nested = FrameParser.load(model, decoding=decoding)
            runs = {
                "crf+map nested": evaluate_parser(nested, test),
                "crf+map default decoding": evaluate_parser(FrameParser.load(model), test),
                "crf text only nested": evaluate_parser(nested, test, use_map=False),
                "keyword baseline": evaluate_parser(KeywordParser(), test),
            }
            for k, rep in runs.items():
                pairs[k].extend(zip(test, rep.predictions, strict=True))
                per_group[k][g] = _row(rep)
            progress(
                f"{g}: chose {decoding}; AcC {runs['crf+map nested'].acc:.3f} "
                f"AgC F1 {runs['crf+map nested'].agc_f1:.3f}"
            )
    pooled = {k: score(v) for k, v in pairs.items()}
    return {
        "pooled": {k: _row(v) for k, v in pooled.items()},
        "bootstrap_95": {k: bootstrap_interval(v) for k, v in pairs.items()},
        "per_subcorpus": per_group,
        "chosen_decoding": chosen,
        "per_frame_crf+map_nested": pooled["crf+map nested"].per_frame,
        "errors_crf+map_nested": pooled["crf+map nested"].errors,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", type=Path, default=ROOT.parent / "shared" / "data" / "huric" / "en")
    ap.add_argument("--reps", type=int, default=15, help="parse-time repetitions per command")
    ap.add_argument("--timing-only", action="store_true", help="only the parse time (no training)")
    ap.add_argument("--folds", type=int, default=0, help="stratified k-fold instead of by subcorpus")
    args = ap.parse_args()
    from dialogue.nlu.data import load_annotated

    load_start = round(os.getloadavg()[0], 2)
    commands = load_annotated([args.corpus])
    t0 = time.perf_counter()
    timing = parse_timing(commands, args.reps) if not args.folds else None
    print(json.dumps(timing))
    report: dict[str, Any] = {}
    if not args.timing_only:
        report = held_out(commands, print, args.folds)
    report = {
        "machine": {
            "cpus": os.cpu_count(),
            "load_avg_1min_at_start": load_start,
            "load_avg_1min_at_end": round(os.getloadavg()[0], 2),
            "python": platform.python_version(),
        },
        "protocol": (
            f"stratified {args.folds}-fold (seed 0) over all of HuRIC"
            if args.folds
            else "leave one HuRIC subcorpus out (train on 4 + supplement, test on the 5th)"
        )
        + "; decoding options chosen by leave-one-subcorpus-out inside each training part",
        "seconds": round(time.perf_counter() - t0, 1),
        **({"parse_time": timing} if timing is not None else {}),
        **report,
    }
    OUT.mkdir(parents=True, exist_ok=True)
    name = "parse_time" if args.timing_only else (f"kfold{args.folds}" if args.folds else "heldout")
    (OUT / f"{name}.json").write_text(json.dumps(report, indent=1) + "\n")
    m = report["machine"]
    md = [
        "# NLU parse time"
        if args.timing_only
        else (f"# NLU, stratified {args.folds}-fold" if args.folds else "# NLU on unseen HuRIC subcorpora"),
        "",
        f"{len(commands)} HuRIC commands. {m['cpus']} CPUs, 1-min load average {m['load_avg_1min_at_start']} "
        f"at the start, {m['load_avg_1min_at_end']} at the end (shared machine, run under nice -n 15).",
        "",
    ]
    if not args.timing_only:
        parsers = list(report["pooled"])
        md += [
            (
                f"{args.folds} stratified folds over all five subcorpora"
                if args.folds
                else "Each subcorpus is tested by a model trained on the other four plus the packaged supplement"
            )
            + "; 'nested': the decoding options chosen by leave-one-subcorpus-out inside the training part.",
            "",
            "| subcorpus | n | " + " | ".join(f"{k} AcC / AgC F1 / head F1 / exact" for k in parsers) + " |",
            "|---|---|" + "---|" * len(parsers),
        ]
        for g in [*report["per_subcorpus"][parsers[0]], "pooled"]:
            cells = []
            for k in parsers:
                r = report["pooled"][k] if g == "pooled" else report["per_subcorpus"][k][g]
                cells.append(
                    f"{r['acc']:.3f} / {r['agc_f1']:.3f} / {r['agc_head_f1']:.3f} / {r['exact']:.3f}"
                )
            n = (
                report["pooled"][parsers[0]]["n"]
                if g == "pooled"
                else report["per_subcorpus"][parsers[0]][g]["n"]
            )
            md.append(f"| {g} | {n} | " + " | ".join(cells) + " |")
        nested, kw = report["pooled"]["crf+map nested"], report["pooled"]["keyword baseline"]
        ci = report["bootstrap_95"]["crf+map nested"]
        md += [
            "",
            f"95 % bootstrap interval over the {nested['n']} commands (2000 resamples), crf+map nested: "
            f"AcC {ci['acc'][0]:.3f}-{ci['acc'][1]:.3f}, AgC F1 {ci['agc_f1'][0]:.3f}-{ci['agc_f1'][1]:.3f}.",
            f"CRF+map (nested) over the keyword baseline: AcC x{nested['acc'] / kw['acc']:.3f}, "
            f"AgC F1 x{nested['agc_f1'] / kw['agc_f1']:.3f}. Targets: AcC >= 0.95 and AgC F1 >= 0.90.",
            "",
            "Decoding chosen per split: "
            + "; ".join(
                f"{g}: {', '.join(f'{k}={v}' for k, v in c['decoding'].items())}"
                for g, c in report["chosen_decoding"].items()
            ),
            "",
        ]
    if timing is None:
        (OUT / f"{name}.md").write_text("\n".join(md) + "\n")
        print("\n".join(md))
        return
    b, a = timing["before"], timing["after"]
    md += [
        f"Parse time (shipped model, {timing['commands']} commands x {timing['repetitions']} repetitions "
        "alternating before/after, median over commands of the per-command median; text only):",
        "",
        "| | wall median ms | wall mean ms | CPU median ms | CPU mean ms |",
        "|---|---|---|---|---|",
        f"| spaCy as it ships | {b['median_ms']} | {b['mean_ms']} | {b['cpu_median_ms']} | {b['cpu_mean_ms']} |",
        f"| with the speed-ups | {a['median_ms']} | {a['mean_ms']} | {a['cpu_median_ms']} | {a['cpu_mean_ms']} |",
        "",
        f"First pass over the commands (the memos filling up), CPU mean: "
        f"{b['first_pass_cpu_mean_ms']} ms before, {a['first_pass_cpu_mean_ms']} ms after. "
        "CPU is the process's CPU time, all threads.",
        f"Machine probe (a pure-Python loop of 10^6 additions): {timing['machine_probe_ms']['at_start']} ms "
        f"at the start, {timing['machine_probe_ms']['at_end']} ms at the end.",
        f"Ratio after/before: wall {timing['ratio_after_over_before']}, CPU {timing['cpu_ratio_after_over_before']}; "
        f"identical output on {timing['identical_output']} of {timing['commands']} commands. Target: under 5 ms.",
    ]
    (OUT / f"{name}.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
