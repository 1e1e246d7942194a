"""Accuracy on a HuRIC subcorpus the model never saw, and training reproducibility.

The shipped model is trained on all of HuRIC, so it is not scored here: this test trains its
own model on four subcorpora (plus the packaged supplement) and tests on the fifth (Rockin2).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from dialogue.nlu import FrameParser
from dialogue.nlu.baseline import KeywordParser
from dialogue.nlu.data import load_annotated, supplement_commands
from dialogue.nlu.evaluate import evaluate_parser, stratified_folds
from dialogue.nlu.training import train_parser, train_parser_on

pytestmark = pytest.mark.slow


def test_unseen_subcorpus_accuracy(huric_en: Path, tmp_path: Path) -> None:
    commands = load_annotated([huric_en])
    train = [c for c in commands if c.group != "Rockin2"]
    test = [c for c in commands if c.group == "Rockin2"]
    assert len(test) == 120 and not {c.text for c in test} & {c.text for c in train}
    model = train_parser_on(train + supplement_commands(), tmp_path / "model")
    parser = FrameParser.load(model)
    crf = evaluate_parser(parser, test)  # each command with its semantic map, as HuRIC gives it
    text_only = evaluate_parser(parser, test, use_map=False)
    keyword = evaluate_parser(KeywordParser(), test)
    # measured: AcC 0.91, AgC F1 0.87 (0.90 / 0.85 before the frame-element exemplars; 0.89 /
    # 0.83 before the map, noun chunks and joint frame/element decoding); keyword baseline:
    # AcC 0.87, AgC F1 0.47
    assert crf.acc >= 0.87 and crf.agc_f1 >= 0.84 and crf.agc_head_f1 >= 0.85
    # Closure with an Agent occurs in Rockin2 only: "can you open the cabinet" gets its Agent
    # from the supplement's exemplars (measured 6 of 7; none without them)
    hit, total = _found(test, crf.predictions, "Closure", "Agent")
    assert total == 7 and hit >= 5
    assert text_only.acc >= 0.82 and text_only.agc_f1 >= 0.75
    assert crf.acc > keyword.acc and crf.agc_f1 > keyword.agc_f1 + 0.1
    assert set(crf.per_frame) >= {"Bringing", "Motion", "Change_operational_state"}


def _found(test, predictions, frame: str, element: str) -> tuple[int, int]:
    """(gold elements of this frame and type found exactly, gold elements of it) over `test`."""

    def norm(text: str) -> str:
        return " ".join(text.lower().split())

    hit = total = 0
    for gold, pred in zip(test, predictions, strict=True):
        got = {(f.frame, t, norm(v)) for f in pred.frames for t, v in f.items}
        for f in gold.frames:
            for e in f.elements:
                if f.name == frame and e.type == element:
                    total += 1
                    hit += (frame, element, norm(e.text)) in got
    return hit, total


def test_frame_elements_one_subcorpus_alone_annotates(huric_en: Path, tmp_path: Path) -> None:
    """Being_in_category, and Cotheme's Manner and Theme, occur (almost) only in Robocup: with
    Robocup held out they are learnt from the supplement's exemplars alone (measured: Item 10 of
    11, Manner 5 of 6, Theme 4 of 4; 1, 0 and 0 before the exemplars and the whole-word span fix)."""
    commands = load_annotated([huric_en])
    train = [c for c in commands if c.group != "Robocup"]
    test = [c for c in commands if c.group == "Robocup"]
    parser = FrameParser.load(train_parser_on(train + supplement_commands(), tmp_path / "model"))
    predictions = evaluate_parser(parser, test).predictions
    hit, total = _found(test, predictions, "Being_in_category", "Item")
    assert total == 11 and hit >= 8
    hit, total = _found(test, predictions, "Cotheme", "Manner")
    assert total == 6 and hit >= 4
    hit, total = _found(test, predictions, "Cotheme", "Theme")
    assert total == 4 and hit >= 3


def test_map_prior_turns_take_with_a_far_place_into_bringing(huric_en: Path, tmp_path: Path) -> None:
    """Release1 alone has "take X on Y on Z" as Bringing; Taking's place phrases are never far
    from its object in the other subcorpora's maps, so with the map prior (`map_weight`) the
    held-out Release1 Bringing commands whose "take" clause has a far place phrase are found
    (measured: 9 of 10 with map_weight 2, 3 without; "take the box from the table to the
    kitchen" among them)."""
    from dialogue.nlu.analysis import analyse
    from dialogue.nlu.features import map_points, map_relation, spatial_relations
    from dialogue.nlu.parser import DecodingOptions

    commands = load_annotated([huric_en])
    train = [c for c in commands if c.group != "Release1"]
    model = train_parser_on(train + supplement_commands(), tmp_path / "model")
    far = []
    for c in commands:
        if c.group != "Release1" or not any(f.name == "Bringing" for f in c.frames):
            continue
        tokens = analyse(c.text)
        spatial = spatial_relations(tokens, map_points(c.entities))
        if any(t.lemma == "take" and map_relation(tokens, spatial, t.i) == "far" for t in tokens):
            far.append(c)
    assert len(far) == 10

    def bringing(weight: float) -> int:
        parser = FrameParser.load(
            model, decoding=DecodingOptions(candidate_marginal=0.001, map_weight=weight)
        )
        return sum(any(f.frame == "Bringing" for f in parser.parse(c.text, c.entities).frames) for c in far)

    assert bringing(0.0) <= 4 and bringing(2.0) >= 8
    relations = FrameParser.load(model).meta["map_relations"]
    assert relations["Taking"].get("far", 0) == 0 and relations["Bringing"]["far"] > 10


def test_supplement_holds_no_huric_sentence(huric_en: Path) -> None:
    """The supplement joins every training part: none of its sentences may be a HuRIC one."""

    def norm(text: str) -> str:
        return " ".join(text.lower().strip(" .!?").split())

    huric = {norm(c.text) for c in load_annotated([huric_en])}
    extra = supplement_commands()
    assert len(extra) >= 50 and {c.group for c in extra} == {"supplement"}
    assert not [c.text for c in extra if norm(c.text) in huric]
    assert not [c for c in extra if c.entities]  # no semantic maps: nothing from HuRIC's


def test_training_is_reproducible(huric_en: Path, tmp_path: Path) -> None:
    a = train_parser([huric_en / "Simpleset"], tmp_path / "a", seed=3)
    b = train_parser([huric_en / "Simpleset"], tmp_path / "b", seed=3)
    for name in ("predicates.crfsuite", "arguments.crfsuite", "model.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes()


def test_folds_are_seeded_and_stratified(huric_en: Path) -> None:
    commands = load_annotated([huric_en / "Rockin1", huric_en / "Simpleset"])
    folds = stratified_folds(commands, 5, seed=1)
    assert folds == stratified_folds(commands, 5, seed=1) != stratified_folds(commands, 5, seed=2)
    assert sorted(i for f in folds for i in f) == list(range(len(commands)))
    assert max(map(len, folds)) - min(map(len, folds)) <= 1


def test_subtree_features_are_kept_in_the_model(huric_en: Path, tmp_path: Path) -> None:
    """A model trained with the span-boundary features says so, and its parser computes them."""
    from dialogue.nlu.training import TrainingConfig

    commands = load_annotated([huric_en / "Simpleset"])
    plain = FrameParser.load(train_parser_on(commands, tmp_path / "plain"))
    model = train_parser_on(commands, tmp_path / "subtree", config=TrainingConfig(subtree_features=True))
    parser = FrameParser.load(model)
    assert parser.meta["config"]["subtree_features"] is True and parser._subtree
    assert not plain._subtree
    assert parser.parse("bring the mug on the table to the kitchen").frames[0].frame == "Bringing"
