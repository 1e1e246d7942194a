"""WER of the default recogniser on HuRIC commands it was not built from, each with its own map.

``benchmarks/speech.py`` scores 17 golden commands. This one scores a larger, seeded sample of
HuRIC commands (the same number from each subcorpus), synthesised with espeak-ng in the speech
benchmark's voices. The pocketsphinx domain LM is built with every sampled sentence held out
(``exclude``), and each command is decoded with the names of its own semantic map added to the LM
(``extra_names``: what the robot knows of the home it is in), as the console does with its
world's entities. The baselines in the same run: the same LM without the map names, and the
LM with the map names decoded with the decoding used before session 17 (language weight 10,
discount mass 0.5; now 7 and 0.3, chosen on the seed-1 sample, which excludes seed 0's commands:
``--seed 1 --exclude-seed 0``).

WER is scored on :func:`dialogue.asr.domain.normalize_text` of both sides, so "bed room" and
"bedroom" differ (two errors); the report also gives the WER with spaces ignored inside such
compounds, for information.

    nice .venv/bin/python benchmarks/speech_huric.py [--per-subcorpus 12] [--seed 0]

Writes benchmarks/results/speech/huric_wer.json and huric_wer.md.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "speech"
sys.path.insert(0, str(Path(__file__).resolve().parent))

from speech import VOICES, machine, synthesise  # noqa: E402  (benchmarks/ is not a package)


def sample_commands(commands: list[Any], per_subcorpus: int, seed: int) -> list[Any]:
    """`per_subcorpus` commands from each subcorpus (all of a smaller one), seeded, in corpus order."""
    by_group: dict[str, list[int]] = defaultdict(list)
    for i, c in enumerate(commands):
        by_group[c.group].append(i)
    rng = random.Random(seed)
    chosen: list[int] = []
    for group in sorted(by_group):
        idx = by_group[group]
        chosen += rng.sample(idx, min(per_subcorpus, len(idx)))
    return [commands[i] for i in sorted(chosen)]


def _joined(text: str) -> str:
    return text.replace(" ", "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", type=Path, default=ROOT.parent / "shared" / "data" / "huric" / "en")
    ap.add_argument("--per-subcorpus", type=int, default=12, help="commands sampled from each subcorpus")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--exclude-seed",
        type=int,
        default=None,
        help="sample from the commands this seed's sample leaves out",
    )
    args = ap.parse_args()
    load_at_start = round(os.getloadavg()[0], 2)
    from dialogue.asr.domain import normalize_text
    from dialogue.asr.metrics import score as wer_score
    from dialogue.asr.pocketsphinx_engine import PocketsphinxConfig, PocketsphinxEngine
    from dialogue.nlu.data import load_annotated

    corpus = load_annotated([args.corpus])
    if args.exclude_seed is not None:
        held = {c.text for c in sample_commands(corpus, args.per_subcorpus, args.exclude_seed)}
        corpus = [c for c in corpus if c.text not in held]
    commands = sample_commands(corpus, args.per_subcorpus, args.seed)
    texts = [c.text for c in commands]
    refs = [normalize_text(t) for t in texts]
    audio = synthesise(texts, VOICES)
    t0 = time.perf_counter()
    plain = PocketsphinxEngine(PocketsphinxConfig(exclude=tuple(texts)))
    with_map: list[Any] = []
    previous: list[Any] = []  # the decoding before session 17
    oov = {"plain": 0, "map": 0}
    n_words = sum(len(r.split()) for r in refs)
    plain_vocab = set(plain.vocabulary)
    for c, ref in zip(commands, refs, strict=True):
        names = tuple(sorted({n for e in c.entities for n in e.names()}))
        engine = PocketsphinxEngine(PocketsphinxConfig(exclude=tuple(texts), extra_names=names))
        with_map.append(engine)
        previous.append(
            PocketsphinxEngine(
                PocketsphinxConfig(
                    exclude=tuple(texts), extra_names=names, language_weight=10.0, discount_mass=0.5
                )
            )
        )
        oov["plain"] += sum(w not in plain_vocab for w in ref.split())
        vocab = set(engine.vocabulary)
        oov["map"] += sum(w not in vocab for w in ref.split())
    build_s = time.perf_counter() - t0
    rows = []
    for vname, clips in audio.items():
        for lm, engines in (
            ("domain + the command's map names", with_map),
            ("domain + map names, previous decoding (lw 10, discount 0.5)", previous),
            ("domain", [plain] * len(clips)),
        ):
            results = [e.transcribe(a, 16_000) for e, a in zip(engines, clips, strict=True)]
            hyps = [r.text for r in results]
            counts = wer_score(zip(refs, hyps, strict=True))
            joined = sum(_joined(r) != _joined(h) for r, h in zip(refs, hyps, strict=True))
            row = {
                "voice": vname,
                "lm": lm,
                "n": len(texts),
                "words": n_words,
                "wer": round(counts.wer, 4),
                "ser": round(counts.ser, 4),
                "ser_ignoring_spaces": round(joined / len(texts), 4),
                "rtf": round(sum(r.decode_s for r in results) / sum(r.audio_s for r in results), 4),
                "errors": [[r, h] for r, h in zip(refs, hyps, strict=True) if r != h],
            }
            rows.append(row)
            print(json.dumps({k: v for k, v in row.items() if k != "errors"}), flush=True)
    groups = sorted({c.group for c in commands})
    report = {
        "machine": machine(load_at_start),
        "sample": {
            "per_subcorpus": args.per_subcorpus,
            "seed": args.seed,
            "exclude_seed": args.exclude_seed,
            "subcorpora": groups,
        },
        "texts": texts,
        "out_of_vocabulary_words": {"of": n_words, **oov},
        "lm_build_s": round(build_s, 2),
        "rows": rows,
    }
    lms = list(dict.fromkeys(r["lm"] for r in rows))
    mean = {lm: round(sum(r["wer"] for r in rows if r["lm"] == lm) / len(audio), 4) for lm in lms}
    report["mean_wer_over_voices"] = mean
    md = [
        "# WER on held-out HuRIC commands, each with its own map's names",
        "",
        f"{len(texts)} HuRIC commands ({args.per_subcorpus} from each of {', '.join(groups)}; seed {args.seed}"
        + (f", none of seed {args.exclude_seed}'s" if args.exclude_seed is not None else "")
        + "), "
        f"{n_words} words, synthesised with espeak-ng. The domain LM is built with all of them held out; "
        f"words missing from its vocabulary: {oov['plain']} without the map names, {oov['map']} with them.",
        "",
        "| LM | mean WER over the voices | ratio to the first |",
        "|---|---|---|",
        *(f"| {lm} | {mean[lm]:.3f} | {mean[lm] / mean[lms[0]]:.3f} |" for lm in lms),
        "",
        "| voice | LM | WER | SER | SER ignoring spaces | RTF |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        md.append(
            f"| {r['voice']} | {r['lm']} | {r['wer']:.3f} | {r['ser']:.3f} | {r['ser_ignoring_spaces']:.3f} | {r['rtf']:.3f} |"
        )
    md += [
        "",
        "SER ignoring spaces: a sentence counts as wrong only if it differs with every space removed "
        '("bed room" / "bedroom" counts as right). WER and SER are on normalize_text words.',
        "",
        f"2-core machine ({os.cpu_count()} CPUs), 1-min load average {load_at_start} at the start, "
        f"{report['machine']['load_avg_1min_at_end']} at the end.",
    ]
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "huric_wer.json").write_text(json.dumps(report, indent=1) + "\n")
    (OUT / "huric_wer.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
