"""Scores and their bootstrap intervals (dialogue.nlu.evaluate)."""

from __future__ import annotations

from pathlib import Path

from dialogue.nlu import FrameParser
from dialogue.nlu.data import load_annotated
from dialogue.nlu.evaluate import bootstrap_interval, evaluate_parser, score


def test_bootstrap_interval_brackets_the_score(parser: FrameParser, huric_en: Path) -> None:
    commands = load_annotated([huric_en])[:80]
    rep = evaluate_parser(parser, commands)
    pairs = list(zip(commands, rep.predictions, strict=True))
    # a parse that misses some of the gold, so the scores are not all 1
    pairs += [(c, parser.parse("go to the kitchen")) for c in commands[:20]]
    rep = score(pairs)
    ci = bootstrap_interval(pairs, reps=500)
    assert ci == bootstrap_interval(pairs, reps=500)  # seeded
    for key, value in (("acc", rep.acc), ("agc_f1", rep.agc_f1)):
        low, high = ci[key]
        assert low <= value <= high, (key, low, value, high)
        assert 0.0 < high - low < 0.3, (key, low, high)
    wide = bootstrap_interval(pairs[:25] + pairs[-15:], reps=500)
    assert wide["acc"][1] - wide["acc"][0] > ci["acc"][1] - ci["acc"][0]  # fewer commands, wider


def test_bootstrap_interval_of_perfect_and_empty_scores(parser: FrameParser) -> None:
    from dialogue.nlu.data import AnnotatedCommand, AnnotatedElement, AnnotatedFrame

    gold = AnnotatedCommand(
        "go to the kitchen", (AnnotatedFrame("Motion", (AnnotatedElement("Goal", "to the kitchen"),)),)
    )
    pred = parser.parse(gold.text)
    assert score([(gold, pred)]).agc_f1 == 1.0
    assert bootstrap_interval([(gold, pred)] * 10, reps=100) == {"acc": [1.0, 1.0], "agc_f1": [1.0, 1.0]}
    assert bootstrap_interval([]) == {"acc": [0.0, 0.0], "agc_f1": [0.0, 0.0]}
