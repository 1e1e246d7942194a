"""What command labels teach the recogniser: WER on HuRIC commands the domain LM lacks, before and
after the home's labels join it.

The console's command labels (``console.annotations``) keep what was said, corrected by the
operator where speech recognition misheard it. The pocketsphinx domain LM takes their sentences
(``extra_sentences``), so a command labelled once is expected the next time. This benchmark
measures that on HuRIC commands held out of the LM, as ``speech_huric.py`` does: a seeded sample
of the same number of commands per subcorpus, synthesised with espeak-ng in the speech
benchmark's voices, each decoded with its own map's names in the LM. Three LMs, in the same run:

- **no labels** (the baseline): the sampled sentences held out of the LM;
- **labels of the other half**: the sample is split in two halves (alternately within each
  subcorpus); each command is decoded with the other half's sentences as labels, so it was never
  labelled itself. Whether labels from the same home help (or harm) commands not labelled;
- **labelled before**: every sampled sentence is a label, the command itself included: the same
  command said again after an operator labelled it.

Scored: WER and SER, and how many transcripts the parser reads as it reads the sentence itself
(the same CFR line: "understood as typed").

    nice .venv/bin/python benchmarks/speech_labels.py [--per-subcorpus 12] [--seed 0]

Writes benchmarks/results/speech/labels.json and labels.md.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "speech"
sys.path.insert(0, str(Path(__file__).resolve().parent))

from speech import VOICES, machine, synthesise  # noqa: E402  (benchmarks/ is not a package)
from speech_huric import sample_commands  # noqa: E402

LMS = ("no labels", "labels of the other half", "labelled before")


def halves(commands: list[Any]) -> list[int]:
    """0 or 1 per command: alternately within each subcorpus, in corpus order."""
    seen: dict[str, int] = {}
    out = []
    for c in commands:
        k = seen.get(c.group, 0)
        out.append(k % 2)
        seen[c.group] = k + 1
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", type=Path, default=ROOT.parent / "shared" / "data" / "huric" / "en")
    ap.add_argument("--per-subcorpus", type=int, default=12, help="commands sampled from each subcorpus")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    load_at_start = round(os.getloadavg()[0], 2)
    from dialogue.asr.domain import normalize_text
    from dialogue.asr.metrics import score as wer_score
    from dialogue.asr.pocketsphinx_engine import PocketsphinxConfig, PocketsphinxEngine
    from dialogue.nlu.data import load_annotated
    from dialogue.nlu.parser import FrameParser

    commands = sample_commands(load_annotated([args.corpus]), args.per_subcorpus, args.seed)
    texts = [c.text for c in commands]
    refs = [normalize_text(t) for t in texts]
    half = halves(commands)
    parser = FrameParser.load()
    as_typed = [parser.parse(r, c.entities).cfr for r, c in zip(refs, commands, strict=True)]
    audio = synthesise(texts, VOICES)
    t0 = time.perf_counter()
    engines: dict[str, list[Any]] = {lm: [] for lm in LMS}
    for c, h in zip(commands, half, strict=True):
        names = tuple(sorted({n for e in c.entities for n in e.names()}))
        others = tuple(t for t, k in zip(texts, half, strict=True) if k != h)
        for lm, labels in zip(LMS, ((), others, tuple(texts)), strict=True):
            config = PocketsphinxConfig(exclude=tuple(texts), extra_names=names, extra_sentences=labels)
            engines[lm].append(PocketsphinxEngine(config))
    build_s = time.perf_counter() - t0
    rows = []
    for vname, clips in audio.items():
        for lm in LMS:
            results = [e.transcribe(a, 16_000) for e, a in zip(engines[lm], clips, strict=True)]
            hyps = [r.text for r in results]
            counts = wer_score(zip(refs, hyps, strict=True))
            same = [
                parser.parse(hyp, c.entities).cfr == typed
                for hyp, c, typed in zip(hyps, commands, as_typed, strict=True)
            ]
            row = {
                "voice": vname,
                "lm": lm,
                "n": len(texts),
                "wer": round(counts.wer, 4),
                "ser": round(counts.ser, 4),
                "understood_as_typed": round(sum(same) / len(same), 4),
                "rtf": round(sum(r.decode_s for r in results) / sum(r.audio_s for r in results), 4),
                "errors": [[r, h] for r, h in zip(refs, hyps, strict=True) if r != h],
            }
            rows.append(row)
            print(json.dumps({k: v for k, v in row.items() if k != "errors"}), flush=True)

    def pooled(lm: str, key: str) -> float:
        sel = [r for r in rows if r["lm"] == lm]
        return round(sum(r[key] for r in sel) / len(sel), 4)  # every voice the same sentences

    summary = {lm: {k: pooled(lm, k) for k in ("wer", "ser", "understood_as_typed")} for lm in LMS}
    base = summary["no labels"]["wer"]
    ratios = {lm: round(summary[lm]["wer"] / base, 3) if base else None for lm in LMS}
    groups = sorted({c.group for c in commands})
    report = {
        "machine": machine(load_at_start),
        "sample": {"per_subcorpus": args.per_subcorpus, "seed": args.seed, "subcorpora": groups},
        "texts": texts,
        "lm_build_s_each": round(build_s / (len(LMS) * len(commands)), 3),
        "summary": summary,
        "wer_ratio_to_no_labels": ratios,
        "rows": rows,
    }
    md = [
        "# What command labels teach the recogniser",
        "",
        f"{len(texts)} HuRIC commands held out of the domain LM ({args.per_subcorpus} from each of "
        f"{', '.join(groups)}; seed {args.seed}), {len(VOICES)} espeak-ng voices, each command decoded "
        "with its own map's names in the LM. Labels are sentences added to the LM (`extra_sentences`), "
        "as the console adds its command labels.",
        "",
        "| LM | WER | SER | understood as typed | WER / no labels |",
        "|---|---|---|---|---|",
    ]
    for lm in LMS:
        s = summary[lm]
        md.append(
            f"| {lm} | {s['wer']:.3f} | {s['ser']:.3f} | {s['understood_as_typed']:.3f} | {ratios[lm]} |"
        )
    md += [
        "",
        "*labels of the other half*: each command decoded with the other half of the sample as labels "
        "(never itself); *labelled before*: every sampled sentence a label, itself included. "
        "Understood as typed: the parser gives the transcript the CFR line it gives the sentence.",
        "",
        "| voice | LM | WER | SER | understood as typed | RTF |",
        "|---|---|---|---|---|---|",
    ]
    md += [
        f"| {r['voice']} | {r['lm']} | {r['wer']:.3f} | {r['ser']:.3f} | {r['understood_as_typed']:.3f} | {r['rtf']:.3f} |"
        for r in rows
    ]
    md += [
        "",
        f"LM build: {report['lm_build_s_each']} s each. 2-core machine ({os.cpu_count()} CPUs), 1-min "
        f"load average {load_at_start} at the start, {report['machine']['load_avg_1min_at_end']} at the end.",
    ]
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "labels.json").write_text(json.dumps(report, indent=1) + "\n")
    (OUT / "labels.md").write_text("\n".join(md) + "\n")
    print("\n".join(md[:12]))


if __name__ == "__main__":
    main()
