"""CommandFrame and the CFR line format."""

from __future__ import annotations

import json

import pytest

from dialogue.frames import CfrSyntaxError, CommandFrame, format_cfr, frames_from_json, parse_cfr


def test_frame_mapping_and_dict() -> None:
    f = CommandFrame("Bringing", {"Theme": "the mug", "Beneficiary": "me"})
    assert f.elements["Theme"] == "the mug" and f.get("Goal") is None
    assert f.to_dict() == {"frame": "Bringing", "elements": {"Theme": "the mug", "Beneficiary": "me"}}
    assert CommandFrame.from_dict(json.loads(json.dumps(f.to_dict()))) == f
    assert f == CommandFrame("Bringing", [("Theme", "the mug"), ("Beneficiary", "me")])
    assert hash(f) == hash(CommandFrame("Bringing", [("Theme", "the mug"), ("Beneficiary", "me")]))
    with pytest.raises(TypeError):
        f.elements["Theme"] = "x"  # type: ignore[index]


def test_cfr_format() -> None:
    frames = [
        CommandFrame("Motion", {"Goal": "to the kitchen"}),
        CommandFrame("Bringing", {"Beneficiary": "me", "Theme": "a glass of water"}),
    ]
    line = format_cfr(frames)
    assert line == 'MOTION(goal:"to the kitchen")#BRINGING(beneficiary:"me",theme:"a glass of water")'
    assert parse_cfr(line) == frames
    assert format_cfr([]) == "" and parse_cfr("") == []


def test_cfr_round_trip_names_and_quotes() -> None:
    frames = [
        CommandFrame("Change_operational_state", {"Device": "the tv", "Operational_state": "on"}),
        CommandFrame("Locating", {"Sought_entity": 'the "red" book'}),
        CommandFrame("Cotheme", {}),
    ]
    line = format_cfr(frames)
    assert line.startswith('CHANGE_OPERATIONAL_STATE(device:"the tv",operational_state:"on")')
    assert parse_cfr(line) == frames
    assert parse_cfr('SEARCHING(theme:"my keys") MOTION( goal : "kitchen" )') == [
        CommandFrame("Searching", {"Theme": "my keys"}),
        CommandFrame("Motion", {"Goal": "kitchen"}),
    ]


@pytest.mark.parametrize(
    "bad", ['MOTION(goal:"x"', "MOTION(goal:x)", '(goal:"x")', 'MOTION(goal:"x" theme:"y")']
)
def test_cfr_syntax_errors(bad: str) -> None:
    with pytest.raises(CfrSyntaxError):
        parse_cfr(bad)


def test_frames_from_json() -> None:
    assert frames_from_json([{"frame": "Motion", "elements": {"Goal": "here"}}]) == [
        CommandFrame("Motion", {"Goal": "here"})
    ]
    with pytest.raises(ValueError):
        frames_from_json([{"elements": {}}])
