"""Parse-time options: span cutting at loose adverbials / coordinations, kept in the model."""

from __future__ import annotations

from dialogue.nlu import FrameParser
from dialogue.nlu.analysis import analyse
from dialogue.nlu.parser import DecodingOptions, _cut_loose_ends


def _cut(text: str, start: int, end: int) -> str:
    tokens = analyse(text)
    s, e = _cut_loose_ends(tokens, start, end)
    return " ".join(t.text for t in tokens[s:e])


def test_cut_loose_ends() -> None:
    assert _cut("follow me slowly", 1, 3) == "me"
    assert _cut("go to the kitchen and then in the bathroom", 1, 9) == "to the kitchen"
    assert _cut("go quickly to the corner", 1, 5) == "to the corner"
    # one subtree: nothing to cut
    assert _cut("bring me the mug on the table", 2, 7) == "the mug on the table"
    assert _cut("follow me very fast", 2, 4) == "very fast"


def test_options_round_trip_and_override() -> None:
    opts = DecodingOptions(cut_loose_ends=True, signature_weight=2.0, candidate_marginal=0.01)
    assert DecodingOptions.from_dict(opts.to_dict()) == opts
    assert DecodingOptions.from_dict(None) == DecodingOptions()
    assert DecodingOptions.from_dict({"cut_loose_ends": True}) == DecodingOptions(cut_loose_ends=True)
    shipped = FrameParser.load()
    assert shipped.decoding == DecodingOptions.from_dict(shipped.meta.get("decoding"))
    plain = FrameParser.load(decoding=DecodingOptions())
    assert plain.decoding == DecodingOptions()
    text = "go to the kitchen and then in the bathroom"
    cut = FrameParser.load(decoding=DecodingOptions(cut_loose_ends=True)).parse(text)
    goals = [e for f in cut.parsed for e in f.elements if e.type == "Goal"]
    assert goals and all("and then" not in e.text for e in goals)
