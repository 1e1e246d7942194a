"""The shipped frame parser: golden commands (not in HuRIC), bad input, speed."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import pytest

from dialogue.frames import CommandFrame, parse_cfr
from dialogue.huric import read_corpus
from dialogue.nlu import FrameParser
from dialogue.nlu.data import supplement_commands
from dialogue.nlu.parser import MAX_CHARS

GOLDEN = Path(__file__).parents[1] / "golden" / "commands.json"
CASES = json.loads(GOLDEN.read_text(encoding="utf-8"))


def test_golden_sentences_are_new(huric_en: Path) -> None:
    seen = {e.command.sentence.lower() for e in read_corpus(huric_en)}
    seen |= {c.text.lower() for c in supplement_commands()}
    assert len(CASES) >= 12
    assert not [c["text"] for c in CASES if c["text"].lower() in seen]


@pytest.mark.parametrize("case", CASES, ids=[c["text"] for c in CASES])
def test_golden(parser: FrameParser, case: dict) -> None:
    result = parser.parse(case["text"])
    assert result.cfr == case["cfr"]
    assert [f.to_dict() for f in result.frames] == case["frames"]
    assert list(result.frames) == parse_cfr(case["cfr"])


def test_result_details(parser: FrameParser) -> None:
    r = parser.parse("Go to the kitchen, and bring me a glass of water!")
    assert r.reason is None and len(r.parsed) == 2
    motion, bringing = r.parsed
    assert motion.lexical_unit == "Go" and 0 < motion.confidence <= 1
    theme = next(e for e in bringing.elements if e.type == "Theme")
    assert theme.text == "a glass of water" and theme.head == "glass"
    assert r.text[theme.start : theme.end] == "a glass of water"
    assert motion.elements[0].head == "kitchen"
    assert r.to_dict()["frames"][0] == {"frame": "Motion", "elements": {"Goal": "to the kitchen"}}
    assert "reason" not in r.to_dict()


@pytest.mark.parametrize(
    "text",
    ["", "   \n\t ", "\x00\x01\x02\x7f", "\ufffd\ufffd", "#@!$%^&*()_+=", "12345 678", "ciao, portami il bicchiere",
     "blorf the zibble", "hello", "你好，请给我拿杯水"],
)  # fmt: skip
def test_bad_input_gives_a_reason(parser: FrameParser, text: str) -> None:
    r = parser.parse(text)
    assert r.frames == () and r.reason is not None and r.reason.startswith("no command understood")
    assert r.to_dict()["frames"] == [] and r.cfr == ""


def test_binary_and_non_str_input(parser: FrameParser) -> None:
    assert parser.parse(bytes(range(256)) * 4).reason is not None  # type: ignore[arg-type]
    assert parser.parse(None).reason == "no command understood: input is not text"  # type: ignore[arg-type]


def test_unknown_verb_is_named(parser: FrameParser) -> None:
    r = parser.parse("please defenestrate the television")
    assert r.frames == () and r.reason is not None and "defenestrate" in r.reason
    assert r.unknown_verbs == ()  # not in CMUdict: not named to the user (the reason has it)
    assert parser.parse("please juggle the oranges").unknown_verbs == ("juggle",)
    assert parser.parse("bring me the mug").unknown_verbs == ()
    assert parser.parse("¿Dónde está la cocina?").unknown_verbs == ()  # a foreign verb is not English


def test_long_input_is_cut_and_said(parser: FrameParser) -> None:
    r = parser.parse("bring me the mug " + "and so on " * 1000)
    assert r.truncated and len(r.text) <= MAX_CHARS
    assert r.reason is not None and "cut" in r.reason
    assert r.frames and r.frames[0].frame == "Bringing"
    noise = parser.parse("x" * 10_000)
    assert noise.frames == () and noise.truncated and noise.reason is not None


def test_parse_is_fast(parser: FrameParser) -> None:
    sentences = [c["text"] for c in CASES] * 3
    parser.parse("warm up the parser")
    # the thread's CPU time: waiting for a core on a loaded machine does not count
    t0 = time.thread_time()
    for s in sentences:
        parser.parse(s)
    ms = (time.thread_time() - t0) * 1000 / len(sentences)
    assert ms < 20, f"{ms:.1f} ms CPU per sentence"  # ~5 ms; loose for slow CI machines


def test_candidates_that_cannot_win_are_skipped_exactly(parser: FrameParser, huric_en: Path) -> None:
    """A candidate frame is not labelled when even the best element-type set could not make it
    beat the best so far: the bound holds for every set seen in training, and parsing without
    the shortcut gives the same frames, elements and confidences."""
    for frame, counts in parser._signatures.items():
        bound = parser._signature_log_bound[frame]
        for types in [*counts, frozenset()]:
            p = parser._signature_p(frame, [type("E", (), {"type": t})() for t in types])
            assert math.log(p) <= bound + 1e-12, (frame, types)
    texts = [ex.command.sentence for ex in read_corpus(huric_en)][:150]
    texts += ["take the box on the table on the couch", "get me a glass of water from the kitchen"]
    calls = 0
    real = parser._elements

    def counting(*args: object, **kwargs: object) -> object:
        nonlocal calls
        calls += 1
        return real(*args, **kwargs)

    def frames(p: FrameParser) -> list[object]:
        return [p.parse(t).parsed for t in texts]

    parser._elements = counting  # type: ignore[method-assign]
    try:
        fast, fast_calls = frames(parser), calls
        calls = 0
        bounds = parser._signature_log_bound
        parser._signature_log_bound = {f: math.inf for f in bounds}
        try:
            full, full_calls = frames(parser), calls
        finally:
            parser._signature_log_bound = bounds
    finally:
        del parser._elements
    assert fast == full
    assert fast_calls < full_calls


def test_thread_safe(parser: FrameParser) -> None:
    from concurrent.futures import ThreadPoolExecutor

    texts = ["follow me", "turn on the lamp", "open the fridge"] * 4
    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(parser.parse, texts))
    assert [r.frames[0].frame for r in results[:3]] == ["Cotheme", "Change_operational_state", "Closure"]
    assert [r.frames for r in results[:3]] * 4 == [r.frames for r in results]


@pytest.mark.parametrize(
    ("text", "cfr"),
    [
        ("go to the kitchen and then to the bedroom", 'MOTION(goal:"to the kitchen")#MOTION(goal:"to the bedroom")'),
        # the second goal elided ("and then [go] in the bathroom"): HuRIC marks it a second Goal
        ("go to the kitchen and then in the bathroom", 'MOTION(goal:"to the kitchen")#MOTION(goal:"in the bathroom")'),
        ("go to the kitchen and bring me a glass of water",
         'MOTION(goal:"to the kitchen")#BRINGING(beneficiary:"me",theme:"a glass of water")'),
        ("go to the kitchen or to the bedroom", 'MOTION(goal:"to the kitchen or to the bedroom")'),  # a choice
        # the CRF tags one Goal over both places; the span is cut at the coordination
        ("go to the kitchen and after that to the bedroom", 'MOTION(goal:"to the kitchen")#MOTION(goal:"to the bedroom")'),
        ("go to the kitchen then to the bedroom", 'MOTION(goal:"to the kitchen")#MOTION(goal:"to the bedroom")'),
        ("go to the kitchen, then to the bedroom and finally to the bathroom",
         'MOTION(goal:"to the kitchen")#MOTION(goal:"to the bedroom")#MOTION(goal:"to the bathroom")'),
        # not cut: the second part is no place phrase of its own
        ("put the mug between the plate and the glass", 'PLACING(theme:"the mug",goal:"between the plate and the glass")'),
    ],
)  # fmt: skip
def test_coordinated_elements_become_frames(parser: FrameParser, text: str, cfr: str) -> None:
    r = parser.parse(text)
    assert r.cfr == cfr
    for frame in r.parsed:  # offsets in the whole sentence, frames in sentence order
        assert all(r.text[e.start : e.end] == e.text for e in frame.elements)
    assert [p.start for p in r.parsed] == sorted(p.start for p in r.parsed)


@pytest.mark.parametrize(
    ("text", "cfr"),
    [
        ("tell me where the mug is", 'BEING_LOCATED(theme:"the mug")'),
        ("go to the kitchen and tell me where the mug is", 'MOTION(goal:"to the kitchen")#BEING_LOCATED(theme:"the mug")'),
        # a yes/no clause is a check
        ("can you tell me if the door is open", 'INSPECTING(ground:"the door",desired_state:"is open")'),
        # an indirect question is parsed as the question it reports: "what do you see"
        ("tell me what you see", 'PERCEPTION_ACTIVE(perceiver_agentive:"you")'),
    ],
)  # fmt: skip
def test_reported_clause_is_parsed_as_the_command(parser: FrameParser, text: str, cfr: str) -> None:
    r = parser.parse(text)
    assert r.cfr == cfr and r.reason is None
    assert all(r.text[e.start : e.end] == e.text for p in r.parsed for e in p.elements)
    assert all(0 <= p.start < len(r.text) for p in r.parsed)  # also a "check" the parser added


def test_reported_clauses_are_unwrapped_one_level_deep(parser: FrameParser) -> None:
    r = parser.parse("say if " * 60 + "the door is open")  # each level would grow the text
    assert r.reason is None or r.reason.startswith("no command understood")
    assert len(r.parsed) <= 3


def test_reported_clause_without_a_command_names_the_verb(parser: FrameParser) -> None:
    r = parser.parse("tell me a joke")
    assert r.frames == () and r.reason is not None and "tell" in r.reason


def test_frames_are_command_frames(parser: FrameParser) -> None:
    (frame,) = parser.parse("put the book on the shelf").frames
    assert frame == CommandFrame("Placing", {"Theme": "the book", "Goal": "on the shelf"})


def test_fuzz_never_raises(parser: FrameParser) -> None:
    import random

    from dialogue.nlu.baseline import KeywordParser

    rng = random.Random(0)
    words = [
        "go",
        "to",
        "the",
        "kitchen",
        "bring",
        "me",
        "a",
        "mug",
        "and",
        "please",
        "turn",
        "on",
        "off",
        "left",
        ",",
        ".",
        "?",
        "'s",
        "n't",
        "3",
        "🙂",
        "é",
    ]
    keyword = KeywordParser()
    for i in range(60):
        if i % 3 == 0:
            text = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200))).decode("latin-1")
        elif i % 3 == 1:
            text = " ".join(rng.choice(words) for _ in range(rng.randrange(1, 30)))
        else:
            text = "".join(chr(rng.randrange(32, 0x3000)) for _ in range(rng.randrange(1, 120)))
        for p in (parser, keyword):
            r = p.parse(text)
            assert bool(r.frames) != bool(r.reason) or r.truncated
