"""WER and understanding of what operators say that HuRIC has no sentence for ("look left").

The dialogue manager answers small talk, "look left", "tell me where the X is", "how many X are
there"; the default recogniser only hears them if its domain LM expects them
(``dialogue.asr.domain.OPERATOR_PHRASES`` and ``OPERATOR_TEMPLATES``). This benchmark speaks
operator utterances with espeak-ng in the speech benchmark's voices, decodes each with the
domain LM built with and without those phrases (the baseline, in the same run), both with the
simulated home's names, and scores WER and how many transcripts the parser and dialogue manager
understand (not "Sorry, I did not understand").

Half the utterances are in the LM as written ("listed"); the other half are variants the LM
does not hold ("robot, look to the left please", "can you tell me how many chairs are in the
kitchen"): the honest measure of whether the phrases generalise.

    nice .venv/bin/python benchmarks/speech_operator.py

Writes benchmarks/results/speech/operator.json and operator.md.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "speech"
sys.path.insert(0, str(Path(__file__).resolve().parent))

from speech import VOICES, machine, synthesise  # noqa: E402  (benchmarks/ is not a package)

#: (utterance, listed): listed ones are in OPERATOR_PHRASES or an OPERATOR_TEMPLATES instance
#: with a name of the simulated home.
UTTERANCES: list[tuple[str, bool]] = [
    ("look left", True),
    ("look behind you", True),
    ("what time is it", True),
    ("who are you", True),
    ("look around", True),
    ("what do you see", True),
    ("tell me where the banana is", True),
    ("go to the kitchen and tell me what is there", True),
    ("where did you put the book", True),
    ("how many chairs are there", True),
    ("robot look to the left please", False),
    ("please look to your right", False),
    ("hello robot what time is it", False),
    ("can you tell me where the coffee mug is", False),
    ("go to the couch and tell me what you see", False),
    ("how many chairs are in the kitchen", False),
    ("tell me what is in the living room", False),
    ("where did you put the banana", False),
    ("what is on the dining table", False),
    ("go to the dining table and look around", False),
    # answers to the robot's questions ("Which can do you mean: ...?", "Do you mean the water bottle?")
    ("yes", True),
    ("never mind", True),
    ("the coffee can", True),
    ("the red one", True),
    ("what are you holding", True),
    ("put it back", True),
    ("yes please robot", False),
    ("the yellow one please", False),
    ("what do you have in your hand", False),
    ("no forget it", False),
    # needs, kinds of things and the map as a whole (session 15)
    ("i am thirsty", True),
    ("bring me something to drink", True),
    ("what rooms are there", True),
    ("what can you bring me", True),
    ("i would like the banana", True),
    ("i am so hungry", False),
    ("could you bring me something to eat please", False),
    ("which things do you know", False),
    ("i would like a drink please", False),
    ("can i have the coffee mug please", False),
    # the robot's task and its last reply
    ("what are you doing", True),
    ("what did you say", True),
    ("robot what are you doing now", False),
    ("sorry what did you say", False),
    # "show me ..." (session 16)
    ("show me the kitchen", True),
    ("show me where the book is", True),
    ("can you show me the living room", False),
    ("please show me where the coffee mug is", False),
]
#: utterances that answer a question of the robot's: understood with one open
ANSWERS = frozenset(
    [
        "yes",
        "never mind",
        "the coffee can",
        "the red one",
        "yes please robot",
        "the yellow one please",
        "no forget it",
    ]
)


def main() -> None:
    load_at_start = round(os.getloadavg()[0], 2)
    from console.runtime import ConsoleRuntime
    from console.world_model import ConsoleWorldModel
    from dialogue.asr.domain import normalize_text
    from dialogue.asr.metrics import score as wer_score
    from dialogue.asr.pocketsphinx_engine import PocketsphinxConfig, PocketsphinxEngine
    from dialogue.manager import (
        DialogueManager,
        asks_to_repeat,
        asks_what_doing,
        asks_what_is_held,
        inventory_question,
    )
    from dialogue.nlu.parser import FrameParser

    runtime = ConsoleRuntime.from_name("sim", image_size=(64, 48), camera_rate_hz=2.0, seed=3)
    world = ConsoleWorldModel(runtime.backend)
    names = tuple(sorted({n for e in world.entities() for n in e.names()}))
    parser = FrameParser.load()
    texts = [t for t, _ in UTTERANCES]
    refs = [normalize_text(t) for t in texts]
    audio = synthesise(texts, VOICES)
    engines = {
        "domain + operator phrases": PocketsphinxEngine(PocketsphinxConfig(extra_names=names)),
        "domain + operator phrases, previous decoding (lw 10, discount 0.5)": PocketsphinxEngine(
            PocketsphinxConfig(extra_names=names, language_weight=10.0, discount_mass=0.5)
        ),
        "domain (baseline)": PocketsphinxEngine(
            PocketsphinxConfig(extra_names=names, operator_phrases=False)
        ),
    }

    from dialogue.frames import CommandFrame

    def understood(text: str, answer: bool = False) -> bool:
        if (
            asks_what_is_held(text)
            or inventory_question(text)
            or asks_what_doing(text)
            or asks_to_repeat(text)
        ):
            return True  # the console answers these itself
        manager = DialogueManager()
        if answer:  # "I know of no can of beans. Which can do you mean: ...?" is open
            asked = CommandFrame("Bringing", {"Beneficiary": "me", "Theme": "the can of beans"})
            manager.ask(asked, "Theme", suggestion="the tomato soup can")
        return manager.respond(text, parser.parse(text).frames).kind != "not_understood"

    gold_understood = sum(understood(t, t in ANSWERS) for t in texts)
    rows: list[dict[str, Any]] = []
    for lm, engine in engines.items():
        for vname, clips in audio.items():
            hyps = [engine.transcribe(a, 16_000).text for a in clips]
            for group, keep in (("listed", True), ("variants", False)):
                idx = [i for i, (_, listed) in enumerate(UTTERANCES) if listed == keep]
                counts = wer_score((refs[i], hyps[i]) for i in idx)
                rows.append(
                    {
                        "lm": lm,
                        "voice": vname,
                        "group": group,
                        "n": len(idx),
                        "wer": round(counts.wer, 4),
                        "ser": round(counts.ser, 4),
                        "understood": sum(understood(hyps[i], texts[i] in ANSWERS) for i in idx),
                        "examples": [[refs[i], hyps[i]] for i in idx if refs[i] != hyps[i]][:4],
                        "transcripts": [[refs[i], hyps[i]] for i in idx],  # every one, for a closer look
                    }
                )
                shown = {k: v for k, v in rows[-1].items() if k not in ("examples", "transcripts")}
                print(json.dumps(shown), flush=True)
    runtime.stop()

    def pooled(lm: str, group: str) -> dict[str, float]:
        sel = [r for r in rows if r["lm"] == lm and r["group"] == group]
        n = sum(r["n"] for r in sel)
        return {
            "wer": round(sum(r["wer"] * r["n"] for r in sel) / n, 4),  # equal words per voice
            "understood": round(sum(r["understood"] for r in sel) / n, 4),
        }

    summary = {lm: {g: pooled(lm, g) for g in ("listed", "variants")} for lm in engines}
    report = {
        "machine": machine(load_at_start),
        "utterances": [{"text": t, "listed": listed} for t, listed in UTTERANCES],
        "understood_from_the_text_itself": gold_understood,
        "summary": summary,
        "rows": rows,
    }
    base, new = summary["domain (baseline)"], summary["domain + operator phrases"]
    md = [
        "# Operator utterances HuRIC lacks: WER and understanding after ASR",
        "",
        f"{len(texts)} utterances ({sum(listed for _, listed in UTTERANCES)} listed in the LM's operator phrases, "
        f"the rest variants it does not hold), {len(VOICES)} espeak-ng voices, the simulated home's names in the LM. "
        f"Understood from the text itself: {gold_understood} of {len(texts)}. The {len(ANSWERS)} answers to the "
        'robot\'s questions ("yes", "the red one", ...) are understood with a question open.',
        "",
        "| LM | listed WER | listed understood | variants WER | variants understood |",
        "|---|---|---|---|---|",
    ]
    for lm, s in summary.items():
        md.append(
            f"| {lm} | {s['listed']['wer']:.3f} | {s['listed']['understood']:.3f} | "
            f"{s['variants']['wer']:.3f} | {s['variants']['understood']:.3f} |"
        )
    ratio = new["variants"]["wer"] / base["variants"]["wer"] if base["variants"]["wer"] else None
    md += [
        "",
        "Understood: the share of transcripts the parser and dialogue manager do not answer with "
        '"Sorry, I did not understand". WER pooled over the voices (each voice the same words).',
        "",
        f"Variants WER, with the operator phrases over without: {ratio:.3f}." if ratio is not None else "",
        "",
        "| LM | voice | group | WER | SER | understood |",
        "|---|---|---|---|---|---|",
    ]
    md += [
        f"| {r['lm']} | {r['voice']} | {r['group']} | {r['wer']:.3f} | {r['ser']:.3f} | {r['understood']}/{r['n']} |"
        for r in rows
    ]
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "operator.json").write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    (OUT / "operator.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    print("\n".join(md[:10]))


if __name__ == "__main__":
    main()
