"""Error analysis of held-out predictions: kinds of error and whether training holds the convention."""

from __future__ import annotations

from dialogue.nlu.data import AnnotatedCommand, AnnotatedElement, AnnotatedFrame
from dialogue.nlu.errors import analyse_errors, format_errors
from dialogue.nlu.parser import ParsedElement, ParsedFrame, ParseResult


def _cmd(
    text: str, frame: str, lu: str, elements: list[tuple[str, str]], group: str = "A"
) -> AnnotatedCommand:
    s = text.index(lu)
    els = []
    for etype, span in elements:
        a = text.index(span)
        els.append(AnnotatedElement(etype, span, a, a + len(span)))
    return AnnotatedCommand(text, (AnnotatedFrame(frame, tuple(els), ((s, s + len(lu)),)),), group=group)


def _pred(text: str, frame: str, lu: str, elements: list[tuple[str, str]]) -> ParseResult:
    els = []
    for etype, span in elements:
        a = text.index(span)
        els.append(ParsedElement(etype, span, a, a + len(span), span.split()[-1]))
    pf = ParsedFrame(frame, lu, tuple(els), 0.9)
    return ParseResult(text, frames=(pf.to_command_frame(),), parsed=(pf,))


def test_kinds_and_conventions() -> None:
    text = "bring the mug on the table to the kitchen"
    gold = _cmd(
        text, "Bringing", "bring", [("Theme", "the mug on the table"), ("Goal", "to the kitchen")], "B"
    )
    boundary = _pred(text, "Bringing", "bring", [("Theme", "the mug"), ("Goal", "to the kitchen")])
    # training that takes such place phrases into the Theme: the held-out convention is known
    takes_in = [
        _cmd(
            "bring the cup on the shelf to the bedroom",
            "Bringing",
            "bring",
            [("Theme", "the cup on the shelf"), ("Goal", "to the bedroom")],
        )
    ]
    a = analyse_errors([(gold, boundary)], {"B": takes_in})
    assert a["counts"]["span boundary"]["events"] == 1
    assert a["counts"]["span boundary"]["fn"] == 1 and a["counts"]["span boundary"]["fp"] == 1
    assert a["tp"] == 1 and a["gold_elements"] == 2
    # no training at all: the convention is absent
    b = analyse_errors([(gold, boundary)], {"B": []})
    assert b["counts"]["span boundary"]["absent"] == 1
    # a wrong frame: its elements go with it; a missing element
    taking = _pred(text, "Taking", "bring", [("Theme", "the mug on the table")])
    c = analyse_errors([(gold, taking)], {"B": takes_in})
    assert c["counts"]["frame set"]["events"] == 1 and c["counts"]["frame set"]["fn"] == 2
    assert c["acc"] == 0.0 and c["ceiling_if_seen_fixed"]["acc"] == 1.0
    missing = _pred(text, "Bringing", "bring", [("Theme", "the mug on the table")])
    d = analyse_errors([(gold, missing)], {"B": takes_in})
    assert d["counts"]["missing element"]["majority"] == 1
    assert d["ceiling_if_majority_fixed"]["agc_f1"] == 1.0
    right = _pred(text, "Bringing", "bring", [("Theme", "the mug on the table"), ("Goal", "to the kitchen")])
    e = analyse_errors([(gold, right)], {"B": takes_in})
    assert e["agc_f1"] == 1.0 and not e["events"]
    assert "| span boundary | 0 |" in format_errors({"run": e})
