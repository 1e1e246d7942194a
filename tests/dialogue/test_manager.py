from dialogue.frames import CommandFrame
from dialogue.manager import DialogueManager, describe


def test_confirms_a_complete_command_in_second_person():
    turn = DialogueManager().respond(
        "bring me the coffee mug",
        [CommandFrame("Bringing", {"Theme": "the coffee mug", "Beneficiary": "me"})],
    )
    assert turn.kind == "execute"
    assert turn.reply == "I will bring the coffee mug to you."
    assert turn.frames[0].frame == "Bringing"


def test_asks_for_a_missing_argument_and_completes_with_the_answer():
    manager = DialogueManager()
    ask = manager.respond("bring me", [CommandFrame("Bringing", {"Beneficiary": "me"})])
    assert ask.kind == "ask" and ask.reply == "What should I bring?" and ask.missing == ("Theme",)
    done = manager.respond("the glasses.", [])
    assert done.kind == "execute"
    assert done.frames[0].get("Theme") == "the glasses"
    assert done.frames[0].get("Beneficiary") == "me"
    assert manager.pending is None


def test_a_new_command_replaces_the_open_question():
    manager = DialogueManager()
    manager.respond("go", [CommandFrame("Motion", {})])
    turn = manager.respond("find my keys", [CommandFrame("Locating", {"Sought_entity": "my keys"})])
    assert turn.kind == "execute" and turn.reply == "I will look for your keys."


def test_says_when_it_did_not_understand():
    turn = DialogueManager().respond("blah", [])
    assert turn.kind == "not_understood" and "did not understand" in turn.reply


def test_multi_frame_plans_read_in_order():
    frames = [
        CommandFrame("Motion", {"Goal": "to the kitchen"}),
        CommandFrame("Taking", {"Theme": "a glass"}),
    ]
    assert DialogueManager().respond("x", frames).reply == "I will go to the kitchen and then take a glass."


def test_describe_covers_every_frame_without_raising():
    for name in ("Placing", "Releasing", "Change_direction", "Cotheme", "Inspecting", "Closure", "Attaching"):
        assert describe(CommandFrame(name, {})) != ""
    assert (
        describe(CommandFrame("Placing", {"Theme": "the book", "Goal": "on the shelf"}))
        == "put the book on the shelf"
    )


def test_a_pronoun_is_not_an_object():
    manager = DialogueManager()
    turn = manager.respond("bring me", [CommandFrame("Bringing", {"Theme": "me"})])
    assert turn.kind == "ask" and turn.reply == "What should I bring?"
    done = manager.respond("my glasses", [])
    assert dict(done.frames[0].items) == {"Beneficiary": "me", "Theme": "my glasses"}
    assert done.reply == "I will bring your glasses to you."
    assert (
        DialogueManager().respond("get something", [CommandFrame("Taking", {"Theme": "something"})]).kind
        == "ask"
    )
