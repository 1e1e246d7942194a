"""What an operator types, through the shipped parser and the dialogue manager: the frames
the console acts on. A retrained model that reads one of these differently fails here (the
retrain of 2026-12-21 made "is this the kitchen" a Being_located of "this", unnoticed because
the console's tests built that frame by hand)."""

import pytest

from dialogue.manager import DialogueManager

CASES = [
    ("go to the kitchen", ["Motion"]),
    ("bring me the coffee mug", ["Bringing"]),
    ("bring me the soup can", ["Bringing"]),
    ("bring me something to drink", ["Bringing"]),
    ("could you bring me something to drink please", ["Bringing"]),
    ("I would like something to eat", ["Bringing"]),
    ("find something to eat", ["Locating"]),
    ("go to the kitchen and bring me the banana", ["Motion", "Bringing"]),
    ("take the book on the shelf", ["Taking"]),
    ("pick up the banana", ["Taking"]),
    ("give me the banana", ["Giving"]),
    ("put the mug on the coffee table", ["Placing"]),
    ("go to the couch and put the book there", ["Motion", "Placing"]),
    ("put it back", ["Placing"]),
    ("put it down", ["Placing"]),
    ("release it", ["Releasing"]),
    ("take me to the kitchen", ["Bringing"]),
    ("come here", ["Motion"]),
    ("move forward 2 meters", ["Motion"]),
    ("turn right", ["Change_direction"]),
    ("robot turn left", ["Change_direction"]),
    ("turn left 90 degrees", ["Change_direction"]),
    ("look to the left and then go to the kitchen", ["Change_direction", "Motion"]),
    ("follow me", ["Cotheme"]),
    ("find my keys", ["Locating"]),
    ("where is the mug", ["Being_located"]),
    ("where are you", ["Being_located"]),
    ("where did you put the book", ["Being_located"]),
    ("tell me where the banana is", ["Being_located"]),
    ("is there a banana in the kitchen", ["Being_located"]),
    ("what is on the dining table", ["Being_located"]),
    ("what is here", ["Being_located"]),
    ("what is in here", ["Being_located"]),
    ("what is the banana on", ["Being_located"]),
    ("how many chairs are there", ["Being_located"]),
    ("the coffee mug is in the kitchen", ["Being_located"]),
    ("is this the kitchen", ["Being_in_category"]),
    ("is the banana yellow", ["Being_in_category"]),
    ("what colour is the mug", ["Being_in_category"]),
    ("look around", ["Perception_active"]),
    ("what do you see", ["Perception_active"]),
    ("check the kitchen", ["Inspecting"]),
    ("do you see the mug", ["Inspecting"]),
    ("close the door", ["Closure"]),
    ("turn on the tv", ["Change_operational_state"]),
]


@pytest.mark.parametrize(("text", "frames"), CASES, ids=[t for t, _ in CASES])
def test_operator_command(parser, text: str, frames: list[str]) -> None:  # type: ignore[no-untyped-def]
    turn = DialogueManager().respond(text, parser.parse(text).frames)
    assert turn.kind == "execute", turn.reply
    assert [f.frame for f in turn.frames] == frames


def test_key_elements_of_the_questions(parser) -> None:  # type: ignore[no-untyped-def]
    def frames(text):  # type: ignore[no-untyped-def]
        return [dict(f.items) for f in DialogueManager().respond(text, parser.parse(text).frames).frames]

    assert frames("is this the kitchen") == [{"Item": "this", "Category": "the kitchen"}]
    assert frames("is the banana yellow") == [{"Item": "the banana", "Category": "yellow"}]
    assert frames("what is in here") == [{"Theme": "what", "Location": "in here"}]
    assert frames("bring me the soup can")[0]["Theme"] == "the soup can"
    for said in ("bring me something to drink", "could you bring me something to drink please"):
        assert frames(said)[0]["Theme"] == "something to drink"
    assert frames("find something to eat") == [{"Sought_entity": "something to eat"}]
