"""Error analysis of held-out predictions: kinds of error and whether training holds the convention."""

from __future__ import annotations

from dialogue.nlu.data import AnnotatedCommand, AnnotatedElement, AnnotatedFrame
from dialogue.nlu.errors import analyse_errors, format_errors, normalise_commands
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


def _two(text: str, taking_agent: bool) -> AnnotatedCommand:
    def el(etype: str, span: str) -> AnnotatedElement:
        a = text.index(span)
        return AnnotatedElement(etype, span, a, a + len(span))

    go, take = text.index("go"), text.index("take")
    theme = text[text.index("the", take) :]
    motion = AnnotatedFrame(
        "Motion", (el("Agent", "you"), el("Goal", text[go + 3 : take - 5])), ((go, go + 2),)
    )
    taking_els = (el("Theme", theme), *((el("Agent", "you"),) if taking_agent else ()))
    return AnnotatedCommand(
        text, (motion, AnnotatedFrame("Taking", taking_els, ((take, take + 4),))), group="A"
    )


def test_normalise_drops_what_training_mostly_leaves_out() -> None:
    commands = [
        _two("could you go to the kitchen and take the cup", True),
        _two("could you go to the bedroom and take the book", False),
        _two("could you go to the garden and take the ball", False),
    ]
    out = normalise_commands(commands)
    taking = [f for c in out for f in c.frames if f.name == "Taking"]
    assert [len(f.elements) for f in taking] == [1, 1, 1]  # "you" of the second verb: mostly not
    motion = [f for c in out for f in c.frames if f.name == "Motion"]
    assert all(len(f.elements) == 2 for f in motion)  # the subject of "go" itself stays
    assert out[1] == commands[1]
