"""Reading annotated commands from JSON: spans are found as whole words."""

from __future__ import annotations

import json
from pathlib import Path

from dialogue.nlu.data import FRAMENET_EXEMPLARS_PATH, SUPPLEMENT_PATH, read_jsonl, supplement_commands


def _one(tmp_path: Path, obj: dict[str, object]):
    path = tmp_path / "c.jsonl"
    path.write_text(json.dumps(obj) + "\n", encoding="utf-8")
    (cmd,) = read_jsonl(path)
    return cmd


def test_spans_are_whole_words(tmp_path: Path) -> None:
    """ "is" is the verb of "this is the kitchen", not the end of "this"; "me" is not in "some"."""
    cmd = _one(
        tmp_path,
        {
            "text": "this is the kitchen",
            "frames": [
                {
                    "frame": "Being_in_category",
                    "lexical_unit": "is",
                    "elements": {"Item": "this", "Category": "the kitchen"},
                }
            ],
        },
    )
    (frame,) = cmd.frames
    assert frame.lexical_unit == ((5, 7),)
    assert [(e.type, e.start, e.end) for e in frame.elements] == [("Item", 0, 4), ("Category", 8, 19)]

    cmd = _one(
        tmp_path,
        {
            "text": "bring some water to me",
            "frames": [{"frame": "Bringing", "elements": {"Beneficiary": "to me"}}],
        },
    )
    assert [(e.start, e.end) for e in cmd.frames[0].elements] == [(17, 22)]
    cmd = _one(
        tmp_path,
        {
            "text": "give some to me",
            "frames": [{"frame": "Giving", "lexical_unit": "give", "elements": {"Recipient": "me"}}],
        },
    )
    assert [(e.start, e.end) for e in cmd.frames[0].elements] == [(13, 15)]


def test_a_span_not_in_the_text_is_unlocated(tmp_path: Path) -> None:
    cmd = _one(
        tmp_path,
        {"text": "bring the mugs", "frames": [{"frame": "Bringing", "elements": {"Theme": "the mug"}}]},
    )
    assert (cmd.frames[0].elements[0].start, cmd.frames[0].elements[0].end) == (None, None)


def test_every_supplement_span_and_lexical_unit_is_located() -> None:
    """Training learns from offsets: a supplementary span that cannot be found is a silent loss."""
    commands = supplement_commands()
    assert SUPPLEMENT_PATH.exists() and FRAMENET_EXEMPLARS_PATH.exists()
    assert len(commands) >= 110 and len({c.text for c in commands}) == len(commands)
    for cmd in commands:
        for frame in cmd.frames:
            assert frame.lexical_unit, (cmd.text, frame.name)
            ((s, e),) = frame.lexical_unit
            assert cmd.text[s:e].strip(), (cmd.text, frame.name)
            for el in frame.elements:
                assert el.start is not None and el.end is not None, (cmd.text, el)
                assert cmd.text[el.start : el.end].lower() == el.text.lower(), (cmd.text, el)
