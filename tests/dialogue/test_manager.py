from dialogue.frames import CommandFrame
from dialogue.manager import (
    DialogueManager,
    again_with,
    also_phrase,
    asks_about_robot,
    asks_to_repeat,
    asks_what_doing,
    asks_what_is_held,
    be_for,
    describe,
    inventory_question,
    is_stop,
    offer_for,
    progressive,
    show_request,
    wanted_thing,
)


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


def test_the_answer_resumes_the_frames_said_around_the_question():
    """ "go to the kitchen and bring me" - "What should I bring?" - "the mug": the Motion said
    before the question is done too, and so is what came after it."""
    manager = DialogueManager()
    frames = [
        CommandFrame("Motion", {"Goal": "to the kitchen"}),
        CommandFrame("Bringing", {"Beneficiary": "me"}),
        CommandFrame("Motion", {"Goal": "to the sofa"}),
    ]
    assert manager.respond("go to the kitchen, bring me, then go to the sofa", frames).kind == "ask"
    done = manager.respond("the mug", [])
    assert [f.frame for f in done.frames] == ["Motion", "Bringing", "Motion"]
    assert done.frames[1].get("Theme") == "the mug"
    assert done.reply == "I will go to the kitchen and then bring the mug to you and then go to the sofa."
    assert (manager.pending, manager.pending_before, manager.pending_after) == (None, (), ())


def test_one_in_an_answer_to_which_stands_for_the_thing_asked_about():
    """The executor asks "Which can do you mean: ...?" through `ask`; "the red one" is the red
    can, "the soup can" is itself, and an answer to "What should I bring?" keeps its "one"."""
    manager = DialogueManager()
    bring = CommandFrame("Bringing", {"Beneficiary": "me", "Theme": "the can on the counter"})
    manager.ask(bring, "Theme")
    assert manager.respond("the red one.", []).frames[0].get("Theme") == "the red can"
    manager.ask(bring, "Theme")
    assert manager.respond("the soup can", []).frames[0].get("Theme") == "the soup can"
    manager.respond("bring me", [CommandFrame("Bringing", {"Beneficiary": "me"})])
    assert manager.respond("a big one", []).frames[0].get("Theme") == "a big one"


def test_yes_takes_the_suggestion_and_no_drops_the_question():
    manager = DialogueManager()
    bring = CommandFrame("Bringing", {"Beneficiary": "me", "Theme": "the bottle of wine"})
    manager.ask(bring, "Theme", suggestion="the water bottle")
    assert manager.respond("yes please", []).frames[0].get("Theme") == "the water bottle"
    manager.ask(bring, "Theme", suggestion="the water bottle")
    turn = manager.respond("no thanks", [])
    assert turn.kind == "social" and manager.pending is None and manager.pending_suggestion is None
    manager.respond("bring me", [CommandFrame("Bringing", {"Beneficiary": "me"})])
    assert manager.respond("nothing", []).reply == "OK, I will not do it."
    manager.respond("bring me", [CommandFrame("Bringing", {"Beneficiary": "me"})])
    turn = manager.respond("yes", [])  # nothing was suggested: the question again
    assert turn.kind == "ask" and turn.reply == "What should I bring?" and manager.pending is not None


def test_what_is_here_asks_about_the_place_however_it_is_parsed():
    manager = DialogueManager()
    turn = manager.respond("what is here", [CommandFrame("Being_located", {"Theme": "what"})])
    assert turn.frames[0].get("Location") == "here" and turn.reply == "I will tell you what is here."
    turn = manager.respond(
        "what's there", [CommandFrame("Being_located", {"Theme": "what", "Location": "there"})]
    )
    assert turn.frames[0].mood != "statement" and turn.reply == "I will tell you what is there."


def test_questions_about_the_robot_itself():
    assert asks_what_is_held("What are you holding?") and asks_what_is_held("what's in your hand")
    assert not asks_what_is_held("what is on the table") and not asks_what_is_held("hold the mug")
    assert asks_about_robot(CommandFrame("Being_located", {"Theme": "the robot"}))
    assert not asks_about_robot(CommandFrame("Being_located", {"Theme": "the robot vacuum"}))
    assert describe(CommandFrame("Being_located", {"Theme": "the robot"})) == "tell you where I am"


def test_a_beneficiary_said_with_for_is_brought_to():
    turn = DialogueManager().respond(
        "could you fetch the laptop for me",
        [CommandFrame("Bringing", {"Agent": "you", "Theme": "the laptop", "Beneficiary": "for me"})],
    )
    assert turn.reply == "I will bring the laptop to you."


def test_a_second_goal_of_the_same_errand_takes_its_object_as_it():
    """ "bring the mug to the kitchen and then to the living room": the parser's second Bringing
    has the Goal only; it is the same mug, not a question."""
    first = CommandFrame("Bringing", {"Theme": "the mug", "Goal": "to the kitchen"})
    turn = DialogueManager().respond(
        "bring the mug to the kitchen and then to the living room",
        [first, CommandFrame("Bringing", {"Goal": "to the living room"})],
    )
    assert turn.kind == "execute", turn.reply
    assert turn.frames[1].items == (("Theme", "it"), ("Goal", "to the living room"))
    assert turn.reply == "I will bring the mug to the kitchen and then bring it to the living room."
    # only from a frame of the same kind: a Taking's theme is not a Placing's
    ask = DialogueManager().respond(
        "take the mug and put down",
        [CommandFrame("Taking", {"Theme": "the mug"}), CommandFrame("Placing", {})],
    )
    assert ask.kind == "ask" and ask.reply == "What should I put down?"


def test_a_new_command_replaces_the_open_question():
    manager = DialogueManager()
    manager.respond("go", [CommandFrame("Motion", {})])
    turn = manager.respond("find my keys", [CommandFrame("Locating", {"Sought_entity": "my keys"})])
    assert turn.kind == "execute" and turn.reply == "I will look for your keys."


def test_a_switching_read_into_another_verb_is_said_with_that_verb():
    # spaCy and the CRF read "sit on the couch" as a Change_operational_state ("on"): the robot
    # says it cannot sit on the couch, not that it cannot switch the couch on
    sit = CommandFrame(
        "Change_operational_state", {"Operational_state": "on", "Device": "the couch"}, lexical_unit="sit"
    )
    assert describe(sit) == "sit on the couch"
    tv = CommandFrame(
        "Change_operational_state", {"Operational_state": "on", "Device": "the tv"}, lexical_unit="turn"
    )
    assert describe(tv) == "switch on the tv"


def test_whole_utterance_questions():
    from dialogue.manager import colour_question, where_question

    assert colour_question("is the banana yellow?") == CommandFrame(
        "Being_in_category", {"Item": "the banana", "Category": "yellow"}
    )
    assert colour_question("is the mug on the table") is None
    assert colour_question("the banana is yellow") is None  # told, not asked
    assert where_question("what is the mug next to?") == CommandFrame("Being_located", {"Theme": "the mug"})
    assert where_question("what is on the table") is None
    turn = DialogueManager().respond(
        "is the mug blue", [CommandFrame("Being_located", {"Theme": "the mug blue"})]
    )
    assert turn.reply == "I will tell you whether the mug is blue."


def test_says_when_it_did_not_understand():
    turn = DialogueManager().respond("blah", [])
    assert turn.kind == "not_understood" and "did not understand" in turn.reply
    # a verb the parser does not know is named, with what the robot can do instead
    turn = DialogueManager().respond("throw away the banana", [], unknown_verbs=["throw"])
    assert turn.kind == "not_understood"
    assert turn.reply.startswith("Sorry, I do not know how to throw. I can go to places")
    turn = DialogueManager().respond("wash and dry it", [], unknown_verbs=["Wash", "dry", "wash"])
    assert turn.reply.startswith("Sorry, I do not know how to wash or dry.")
    turn = DialogueManager().respond("could you please juggle", [], unknown_verbs=["juggle"])
    assert turn.reply.startswith("Sorry, I do not know how to juggle.")
    # a verb inside a question or a statement is not a command the robot lacks
    turn = DialogueManager().respond("what do you know about", [], unknown_verbs=["know"])
    assert turn.reply == "Sorry, I did not understand. Could you say it again?"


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


def test_replies_use_the_verb_that_evoked_the_frame():
    reply = DialogueManager().respond
    close = CommandFrame("Closure", {"Container_portal": "the door"}, lexical_unit="close")
    assert reply("close the door", [close]).reply == "I will close the door."  # the door fills it
    opened = CommandFrame("Closure", {"Containing_object": "the fridge"}, lexical_unit="open")
    assert reply("open the fridge", [opened]).reply == "I will open the fridge."
    # without the lexical unit (a frame from JSON or CFR) the reply says both rather than guess
    assert (
        describe(CommandFrame("Closure", {"Containing_object": "the fridge"})) == "open or close the fridge"
    )
    assert (
        describe(CommandFrame("Attaching", {"Item": "the charger"}, lexical_unit="plug"))
        == "plug in the charger"
    )
    assert (
        describe(CommandFrame("Manipulation", {"Entity": "the button"}, lexical_unit="push"))
        == "push the button"
    )
    assert describe(CommandFrame("Manipulation", {})) == "carry out the manipulation command"
    assert describe(CommandFrame("Perception_active", {"Phenomenon": "at me"})) == "look at you"
    device = CommandFrame("Change_operational_state", {"Device": "the coffee machine"}, lexical_unit="start")
    assert describe(device) == "start the coffee machine"
    assert describe(CommandFrame("Change_operational_state", {"Device": "the tv"}, lexical_unit="turn")) == (
        "turn on or off the tv"
    )


def test_the_lexical_unit_survives_a_question_and_is_not_part_of_equality():
    manager = DialogueManager()
    ask = manager.respond("close it", [CommandFrame("Closure", {}, lexical_unit="close")])
    assert ask.kind == "ask" and ask.reply == "What should I close?"
    done = manager.respond("the window", [])
    assert done.reply == "I will close the window." and done.frames[0].lexical_unit == "close"
    assert CommandFrame("Closure", {"Theme": "x"}, lexical_unit="open") == CommandFrame(
        "Closure", {"Theme": "x"}
    )
    assert CommandFrame("Closure", {}, lexical_unit="open").to_dict() == {"frame": "Closure", "elements": {}}


def test_checks_and_statements_are_confirmed_as_checks():
    inspect = CommandFrame("Inspecting", {"Ground": "the oven", "Desired_state": "is on"})
    assert describe(inspect) == "check whether the oven is on"
    assert describe(CommandFrame("Inspecting", {"Ground": "the oven", "Desired_state": "hot"})) == (
        "check whether the oven is hot"
    )
    located = CommandFrame("Being_located", {"Theme": "a cup", "Location": "on the table"})
    assert describe(located) == "check whether a cup is on the table"
    assert describe(CommandFrame("Being_located", {"Theme": "the mug"})) == "tell you where the mug is"


def test_the_shipped_parser_gives_the_manager_its_verbs():
    from dialogue.nlu.parser import FrameParser

    parser = FrameParser.load()
    for text, reply in [
        ("open the fridge", "I will open the fridge."),
        ("please close the door", "I will close the door."),
        ("check if the oven is on", "I will check whether the oven is on."),
    ]:
        result = parser.parse(text)
        assert DialogueManager().respond(text, result.frames).reply == reply, text
        assert "lexical_unit" not in result.to_dict()["frames"][0]  # the JSON stays HuRIC's


def test_a_place_inside_a_yes_no_question_is_the_location_asked_about():
    frame = CommandFrame("Being_located", {"Theme": "the mug in the kitchen"})
    turn = DialogueManager().respond("is the mug in the kitchen", [frame])
    assert dict(turn.frames[0].items) == {"Theme": "the mug", "Location": "in the kitchen"}
    assert turn.reply == "I will check whether the mug is in the kitchen."
    # not a question: the phrase stays as parsed
    turn = DialogueManager().respond("the mug in the kitchen", [frame])
    assert dict(turn.frames[0].items) == {"Theme": "the mug in the kitchen"}


def test_turns_say_their_angle_and_statements_agree_in_person():
    assert describe(CommandFrame("Change_direction", {"Direction": "left", "Angle": "by 90 degrees"})) == (
        "turn left by 90 degrees"
    )
    assert describe(CommandFrame("Change_direction", {"Angle": "45 degrees"})) == "turn by 45 degrees"
    assert describe(CommandFrame("Being_in_category", {"Item": "I", "Category": "thirsty"})) == (
        "tell you whether you are thirsty"
    )


def test_stop_is_recognised_but_not_inside_other_commands():
    for text in ["stop", "Stop!", "robot, stop it now!", "please stop", "cancel that", "halt", "don't move",
                 "stop following me", "wait here", "stay here"]:  # fmt: skip
        assert is_stop(text), text
    for text in ["stop the tv", "go to the bus stop", "bus stop", "wait for me in the kitchen", ""]:
        assert not is_stop(text), text


def test_a_move_with_a_direction_needs_no_goal():
    turn = DialogueManager().respond("move forward 2 meters", [
        CommandFrame("Motion", {"Direction": "forward", "Distance": "2 meters"}, lexical_unit="move")
    ])  # fmt: skip
    assert turn.kind == "execute" and turn.reply == "I will move forward 2 meters."
    assert DialogueManager().respond("go", [CommandFrame("Motion", {})]).kind == "ask"


def test_greetings_and_thanks_are_answered_not_misunderstood():
    manager = DialogueManager()
    assert manager.respond("hello robot", []).reply == "Hello! What can I do for you?"
    assert manager.respond("bring me", [CommandFrame("Bringing", {"Beneficiary": "me"})]).kind == "ask"
    thanks = manager.respond("thank you", [])
    assert thanks.kind == "social" and thanks.reply == "You are welcome."
    assert manager.pending is not None  # "thank you" is not taken for the thing to bring
    assert manager.respond("the laptop", []).frames[0].get("Theme") == "the laptop"
    assert "bring me the coffee mug" in DialogueManager().respond("what can you do?", []).reply
    assert DialogueManager().respond("hello asdf qwerty", []).kind == "not_understood"


def test_is_or_are_follows_the_head_noun():
    for phrase, be in [("the keys", "are"), ("my glasses", "are"), ("the mug and the cup", "are"),
                       ("two sinks", "are"), ("six chairs", "are"), ("a lot of couches", "are"),
                       ("two abat jour", "are"), ("the lights in the bathroom", "are"),
                       ("a bed with two lamps", "is"), ("a pack of napkins", "is"), ("the glass", "is"),
                       ("the bus", "is"), ("the book that is on the shelves", "is"), ("", "is")]:  # fmt: skip
        assert be_for(phrase) == be, phrase


def test_replies_read_as_english():
    assert (
        describe(CommandFrame("Locating", {"Sought_entity": "for the coffee cups"}))
        == "look for the coffee cups"
    )
    switch = CommandFrame("Change_operational_state", {"Operational_state": "on", "Device": "it"})
    assert describe(switch) == "switch it on"
    for goal in ("next to the door", "straight to the kitchen", "over to the sofa", "in front of the tv"):
        assert describe(CommandFrame("Motion", {"Goal": goal})) == f"go {goal}"
    assert describe(CommandFrame("Motion", {"Goal": "the kitchen"})) == "go to the kitchen"
    lights = CommandFrame("Inspecting", {"Ground": "the lights", "Desired_state": "off"})
    assert describe(lights) == "check whether the lights are off"
    guide = CommandFrame("Bringing", {"Agent": "you", "Theme": "me", "Goal": "to the laundry room"})
    turn = DialogueManager().respond("robot can you take me to the laundry room", [guide])
    assert turn.kind == "execute" and turn.reply == "I will take you to the laundry room."


def test_statements_are_acknowledged_and_questions_stay_questions():
    bread = CommandFrame("Being_located", {"Theme": "some bread", "Location": "on the desk"})
    turn = DialogueManager().respond("there is some bread on the desk", [bread])
    assert turn.reply == "OK, some bread is on the desk." and turn.frames[0].mood == "statement"
    assert turn.frames[0] == bread  # the mood is not part of what was understood
    you = CommandFrame("Being_located", {"Theme": "you", "Location": "in the bedroom"})
    bed = CommandFrame("Being_located", {"Theme": "the bed", "Location": "between two lamps"})
    turn = DialogueManager().respond("you are in the bedroom and the bed is between two lamps", [you, bed])
    assert (
        turn.kind == "execute" and turn.reply == "OK, I am in the bedroom and the bed is between two lamps."
    )
    lamps = CommandFrame("Being_located", {"Theme": "a bed with two lamps"})
    assert DialogueManager().respond("there is a bed with two lamps", [lamps]).reply == (
        "OK, there is a bed with two lamps."
    )
    for question in ("where is the mug", "is the mug on the desk", "tell me where the mug is",
                     "the mug is where?", "I wonder where the mug is", "robot do you know where the mug is"):  # fmt: skip
        frame = CommandFrame("Being_located", {"Theme": "the mug"})
        turn = DialogueManager().respond(question, [frame])
        assert turn.frames[0].mood == "" and turn.reply == "I will tell you where the mug is.", question
    thirsty = CommandFrame("Being_in_category", {"Item": "I", "Category": "thirsty"})
    bring = CommandFrame("Bringing", {"Beneficiary": "me", "Theme": "the water"})
    turn = DialogueManager().respond("I am thirsty, bring me the water", [thirsty, bring])
    assert turn.reply == "OK, you are thirsty. I will bring the water to you."


def test_frames_inside_other_frames_are_folded():
    laptop = [CommandFrame("Bringing", {"Theme": "the laptop", "Goal": "on the couch"}),
              CommandFrame("Being_located", {"Theme": "that", "Location": "on the table"})]  # fmt: skip
    turn = DialogueManager().respond("take the laptop that is on the table on the couch", laptop)
    assert [f.frame for f in turn.frames] == [
        "Bringing"
    ] and turn.reply == "I will bring the laptop to the couch."
    bathroom = [
        CommandFrame(
            "Being_in_category", {"Item": "this", "Category": "a bathroom where the door is on the right"}
        ),
        CommandFrame("Being_located", {"Theme": "the door", "Place": "on the right"}),
    ]
    turn = DialogueManager().respond("this is a bathroom where the door is on the right", bathroom)
    assert [f.frame for f in turn.frames] == ["Being_in_category"]
    assert turn.reply == "OK, this is a bathroom where the door is on the right."
    clothes = [
        CommandFrame("Inspecting", {"Ground": "there 's clothes in the washing machine"}),
        CommandFrame("Being_located", {"Theme": "clothes", "Location": "in the washing machine"}),
    ]
    turn = DialogueManager().respond("check if there 's clothes in the washing machine", clothes)
    assert [f.frame for f in turn.frames] == ["Being_located"] and turn.frames[0].mood == ""
    assert turn.reply == "I will check whether clothes are in the washing machine."
    tv = [CommandFrame("Inspecting", {"Ground": "the tv"}),
          CommandFrame("Being_located", {"Theme": "the tv", "Location": "on the table"})]  # fmt: skip
    turn = DialogueManager().respond("robot please check whether the tv is on the table", tv)
    assert [f.frame for f in turn.frames] == ["Being_located"]
    state = CommandFrame("Inspecting", {"Ground": "the mug", "Desired_state": "is on the table"})
    turn = DialogueManager().respond("check whether the mug is on the table", [state])
    assert dict(turn.frames[0].items) == {"Theme": "the mug", "Location": "on the table"}


def test_a_direction_said_as_an_area_is_a_direction():
    frame = CommandFrame("Motion", {"Theme": "you", "Distance": "a little bit", "Area": "to the right"})
    turn = DialogueManager().respond("can you move a little bit to the right", [frame])
    assert turn.kind == "execute" and turn.frames[0].get("Direction") == "to the right"


def test_a_room_question_keeps_its_item():
    frame = CommandFrame("Being_in_category", {"Category": "this the kitchen"})
    turn = DialogueManager().respond("is this the kitchen", [frame])
    assert dict(turn.frames[0].items) == {"Item": "this", "Category": "the kitchen"}
    assert turn.frames[0].mood == "" and turn.reply == "I will tell you whether this is the kitchen."


def test_look_in_a_direction_is_a_turn_whatever_the_parse():
    manager = DialogueManager()
    for text, frames, way in [
        ("look left", [], "left"),
        (
            "robot, look to the right please",
            [CommandFrame("Perception_active", {"Phenomenon": "to the"})],
            "right",
        ),
        ("look behind you", [CommandFrame("Locating", {"Sought_entity": "behind you"})], "around"),
    ]:
        turn = manager.respond(text, frames)
        assert turn.kind == "execute", text
        assert turn.frames == (CommandFrame("Change_direction", {"Direction": way}),)
        assert turn.reply == f"I will turn {way}."
    looking = manager.respond(
        "look at the couch", [CommandFrame("Perception_active", {"Phenomenon": "at the couch"})]
    )
    assert looking.frames[0].frame == "Perception_active"  # a thing to look at is not a direction


def test_a_look_clause_of_a_compound_command_is_a_turn_in_its_place():
    manager = DialogueManager()
    left = CommandFrame("Change_direction", {"Direction": "left"})
    go = CommandFrame("Motion", {"Goal": "to the kitchen"}, lexical_unit="go")
    bring = CommandFrame("Bringing", {"Beneficiary": "me", "Theme": "the mug"}, lexical_unit="bring")
    stray = CommandFrame("Perception_active", {"Phenomenon": "to the"}, lexical_unit="look")
    for text, frames, expected in [
        ("look to the left and then go to the kitchen", [stray, go], (left, go)),
        ("look left and go to the kitchen", [go], (left, go)),  # spaCy: "look" an auxiliary
        ("go to the kitchen and then look to the left", [go, stray], (go, left)),
        (
            "go to the kitchen, look left, then bring me the mug",
            [go, CommandFrame("Locating", lexical_unit="look"), bring],
            (go, left, bring),
        ),
    ]:
        turn = manager.respond(text, frames)
        assert turn.kind == "execute", text
        assert turn.frames == expected, text
    turn = manager.respond("look left and go to the kitchen", [go])
    assert turn.reply == "I will turn left and then go to the kitchen."
    # a thing to look for or at stays what it is
    keys = CommandFrame("Locating", {"Sought_entity": "for my keys"}, lexical_unit="look")
    turn = manager.respond("look for my keys and then look to the right", [keys, stray])
    assert turn.frames == (keys, CommandFrame("Change_direction", {"Direction": "right"}))
    couch = CommandFrame("Perception_active", {"Phenomenon": "at the couch"}, lexical_unit="look")
    assert manager.respond("look at the couch and then go to the kitchen", [couch, go]).frames == (couch, go)


def test_one_and_some_stand_for_the_thing_named_before_them():
    manager = DialogueManager()
    cases = [
        ("i need a mug could you bring me one", "one", "a mug"),
        (
            "i would like to read an architecture magazine can you bring me one",
            "one",
            "an architecture magazine",
        ),
        ("I need some coffee cups, could you bring me some", "some", "some coffee cups"),
        ("i would like some cutlery can you get me some", "some", "some cutlery"),
        ("there are some books on the shelf, take one", "one", "one of the books"),
        ("i need my watch, find it please", "it", "my watch"),
        ("i lost my glasses, can you bring me one", "one", "one of my glasses"),
    ]
    for text, said, meant in cases:
        slot = "Sought_entity" if "find" in text else "Theme"
        frame = CommandFrame("Locating" if "find" in text else "Bringing", {slot: said})
        turn = manager.respond(text, [frame])
        assert turn.kind == "execute", text
        assert turn.frames[-1].get(slot) == meant, text
    # a place is not a thing to bring: the question stays
    turn = manager.respond("I am in the kitchen, bring me one", [CommandFrame("Bringing", {"Theme": "one"})])
    assert turn.kind == "ask" and turn.reply == "What should I bring?"
    # "it" after a frame that names an object is left to the executor (that object)
    take = CommandFrame("Taking", {"Theme": "the mug"})
    put = CommandFrame("Placing", {"Theme": "it", "Goal": "on the sofa"})
    assert manager.respond("take the mug and put it on the sofa", [take, put]).frames == (take, put)
    # ... and "one" resolved first counts as naming it
    grab = CommandFrame("Taking", {"Theme": "one", "Source": "from the fridge"})
    bring = CommandFrame("Bringing", {"Theme": "it", "Goal": "here"})
    turn = manager.respond(
        "i would like some beer can you grab one from the fridge and bring it here", [grab, bring]
    )
    assert [f.get("Theme") for f in turn.frames] == ["a beer", "it"]
    # a place is what "it" is when nothing else was named; the vocative "robot" never is
    go = CommandFrame("Motion", {"Goal": "to the washing machine"})
    switch = CommandFrame("Change_operational_state", {"Device": "it", "Operational_state": "on"})
    turn = manager.respond("robot could you please move to the washing machine and turn it on", [go, switch])
    assert turn.frames[-1].get("Device") == "the washing machine"


def test_what_is_there_and_what_do_you_see_are_about_a_place():
    turn = DialogueManager().respond(
        "what is there", [CommandFrame("Being_in_category", {"Item": "what", "Category": "there"})]
    )
    assert turn.frames == (CommandFrame("Being_located", {"Theme": "what", "Location": "there"}),)
    assert turn.reply == "I will tell you what is there."
    turn = DialogueManager().respond("what do you see", [CommandFrame("Inspecting", {"Inspector": "you"})])
    assert turn.kind == "execute" and turn.frames == (CommandFrame("Perception_active"),)
    # "what is this": still a question of category
    turn = DialogueManager().respond(
        "what is this", [CommandFrame("Being_in_category", {"Item": "what", "Category": "this"})]
    )
    assert turn.frames[0].frame == "Being_in_category"


def test_where_did_you_put_it_asks_where_it_is():
    turn = DialogueManager().respond(
        "where did you put the book",
        [CommandFrame("Closure", {"Agent": "you", "Containing_object": "the book"})],
    )
    assert turn.frames == (CommandFrame("Being_located", {"Theme": "the book"}),)
    assert turn.reply == "I will tell you where the book is."
    put = DialogueManager().respond(
        "put the book on the shelf", [CommandFrame("Placing", {"Theme": "the book", "Goal": "on the shelf"})]
    )
    assert put.frames[0].frame == "Placing"


def test_small_talk_wins_over_a_parse_and_keeps_the_open_question():
    manager = DialogueManager()
    manager.respond("bring me", [CommandFrame("Bringing", {"Beneficiary": "me"})])
    turn = manager.respond(
        "who are you", [CommandFrame("Being_in_category", {"Item": "who", "Category": "you"})]
    )
    assert turn.kind == "social" and turn.reply == "I am the service robot of this home."
    assert manager.pending is not None  # "What should I bring?" is still open


def test_how_many_is_a_count_of_what_is_where():
    turn = DialogueManager().respond(
        "how many chairs are there",
        [CommandFrame("Being_in_category", {"Item": "how many chairs", "Category": "there"})],
    )
    assert turn.frames == (CommandFrame("Being_located", {"Theme": "how many chairs", "Location": "there"}),)
    assert turn.reply == "I will tell you how many chairs there are."
    turn = DialogueManager().respond(
        "how many cups are in the kitchen",
        [CommandFrame("Being_located", {"Theme": "how many cups", "Location": "in the kitchen"})],
    )
    assert turn.reply == "I will tell you how many cups are in the kitchen."


def test_look_around_after_a_trip_is_a_look_not_a_search():
    turn = DialogueManager().respond(
        "go to the couch and look around",
        [CommandFrame("Motion", {"Goal": "to the couch"}), CommandFrame("Locating", {}, lexical_unit="look")],
    )
    assert turn.kind == "execute"
    assert turn.frames[1] == CommandFrame("Perception_active")
    assert turn.reply == "I will go to the couch and then look around."


def test_describes_a_colour_question_and_an_errand_here():
    asked = CommandFrame("Being_in_category", {"Item": "what color", "Category": "the mugs"})
    assert describe(asked) == "tell you what colour the mugs are"
    here = CommandFrame("Bringing", {"Theme": "the banana", "Goal": "here"})
    assert describe(here) == "bring the banana here"
    assert describe(CommandFrame("Bringing", {"Theme": "the banana", "Goal": "to the kitchen"})) == (
        "bring the banana to the kitchen"
    )


def test_a_need_said_gets_an_offer_and_a_yes_brings_it():
    """ "I am thirsty" is not a command, but the robot offers: "yes" brings something to drink,
    an answer naming a thing brings that (its "please" dropped), "no" drops the offer."""
    manager = DialogueManager()
    turn = manager.respond("I am so thirsty", [])
    assert (turn.kind, turn.reply) == ("ask", "Shall I bring you something to drink?")
    turn = manager.respond("yes please", [])
    assert turn.kind == "execute" and turn.frames[0].frame == "Bringing"
    assert dict(turn.frames[0].items) == {"Beneficiary": "me", "Theme": "something to drink"}
    hungry = CommandFrame("Being_in_category", {"Item": "I", "Category": "hungry"})
    assert manager.respond("I'm hungry", [hungry]).reply == "Shall I bring you something to eat?"
    assert manager.respond("the banana please", []).frames[0].get("Theme") == "the banana"
    assert manager.respond("I am bored", []).reply == "Shall I bring you something to read?"
    assert manager.respond("no", []).reply == "OK, I will not do it." and manager.pending is None
    assert offer_for("I am thirsty, bring me the water") is None  # that one says what it wants


def test_a_wish_for_a_thing_is_a_request_to_bring_it():
    manager = DialogueManager()
    turn = manager.respond("I would like something to drink, please", [])
    assert turn.kind == "execute" and dict(turn.frames[0].items) == {
        "Beneficiary": "me",
        "Theme": "something to drink",
    }
    assert wanted_thing("can I have the banana") == "the banana"
    assert wanted_thing("I want to go to the kitchen") is None  # a command the parser reads itself
    manager.respond("I'm hungry", [])
    turn = manager.respond("I'd like the cracker box", [])  # answers the open offer
    assert turn.kind == "execute" and turn.frames[0].get("Theme") == "the cracker box"


def test_something_to_drink_is_the_thing_asked_for_not_a_goal():
    said = "bring me something to drink"
    frame = CommandFrame("Bringing", {"Beneficiary": "me", "Theme": "something", "Goal": "to drink"})
    turn = DialogueManager().respond(said, [frame])
    assert dict(turn.frames[0].items) == {"Beneficiary": "me", "Theme": "something to drink"}
    said = "is there something to eat in the kitchen"
    frame = CommandFrame("Being_located", {"Theme": "something", "Location": "there"})
    turn = DialogueManager().respond(said, [frame])
    assert dict(turn.frames[0].items) == {"Theme": "something to eat", "Location": "in the kitchen"}


def test_questions_about_the_map_as_a_whole():
    assert inventory_question("what rooms are there?") == "areas"
    assert inventory_question("Robot, which rooms do you know") == "areas"
    assert inventory_question("what objects are on your map") == "things"
    assert inventory_question("what things are in the house") == "things"
    assert inventory_question("which pieces of furniture do you know") == "furniture"
    assert inventory_question("which places do you know") == "places"
    assert inventory_question("what can you bring me") == "bring"
    assert inventory_question("what is in the kitchen") is None  # a place asked about: the parser's
    assert inventory_question("what rooms are there in the kitchen") is None


def test_and_the_banana_says_the_command_before_again_of_it():
    manager = DialogueManager()
    bring = CommandFrame("Bringing", {"Beneficiary": "me", "Theme": "the mug"})
    manager.respond("bring me the mug", [bring])
    turn = manager.respond("and the banana", [])
    assert turn.kind == "execute" and dict(turn.frames[0].items) == {
        "Beneficiary": "me",
        "Theme": "the banana",
    }
    assert turn.reply == "I will bring the banana to you."
    asked = CommandFrame("Being_located", {"Theme": "what", "Location": "on the dining table"})
    manager.respond("what is on the dining table", [asked])
    turn = manager.respond("and the coffee table?", [])  # a question still, of the other table
    assert turn.frames[0].get("Location") == "on the coffee table" and turn.frames[0].mood != "statement"
    assert also_phrase("the book too") == "the book" and also_phrase("what about the book?") == "the book"
    assert also_phrase("me too") is None and also_phrase("bring me the book") is None
    take = (
        CommandFrame("Taking", {"Theme": "the book"}),
        CommandFrame("Bringing", {"Theme": "it", "Beneficiary": "to me"}),
    )
    again = again_with(take, "the banana")
    assert [dict(f.items) for f in again] == [
        {"Theme": "the banana"},
        {"Theme": "it", "Beneficiary": "to me"},
    ]
    check = (CommandFrame("Being_located", {"Theme": "the mug", "Location": "in the kitchen"}),)
    assert again_with(check, "the living room", is_place=lambda p: "room" in p)[0].get("Location") == (
        "in the living room"
    )
    assert again_with((CommandFrame("Motion", {"Goal": "to the kitchen"}),), "the couch")[0].get("Goal") == (
        "to the couch"
    )
    assert DialogueManager().respond("and the banana", []).kind == "not_understood"  # nothing said before


def test_questions_of_the_task_and_of_the_last_reply():
    assert asks_what_doing("what are you doing?") and asks_what_doing("robot, are you busy")
    assert asks_what_doing("where are you going") and not asks_what_doing("where are you")
    assert asks_to_repeat("what did you say?") and asks_to_repeat("could you repeat that please")
    assert asks_to_repeat("pardon?") and not asks_to_repeat("repeat after me")
    assert progressive("bring the mug to you") == "bringing the mug to you"
    assert progressive("put the book on the shelf") == "putting the book on the shelf"
    assert progressive("take the banana") == "taking the banana"
    assert progressive("see the kitchen") == "seeing the kitchen"


def test_show_me_leads_the_way_or_says_where():
    turn = DialogueManager().respond("show me the kitchen", [])
    assert turn.kind == "execute" and dict(turn.frames[0].items) == {"Theme": "me", "Goal": "to the kitchen"}
    assert turn.reply == "I will take you to the kitchen."
    assert show_request("can you show me where the banana is") == CommandFrame(
        "Being_located", {"Theme": "the banana"}, lexical_unit="be"
    )
    assert show_request("show me the way to the living room").get("Goal") == "to the living room"  # type: ignore[union-attr]
    assert show_request("show me") is None and show_request("show me something") is None
