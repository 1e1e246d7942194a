"""The dialogue manager: from what the parser understood to what the robot says and does.

It confirms understood commands ("I will bring the coffee mug to you"), asks for a missing
required argument ("What should I bring?") and completes the command with the next answer,
and says when it did not understand. It knows nothing about robots or perception: the
console executes the frames it releases and reports back.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import TYPE_CHECKING, Literal

from .frames import CommandFrame
from .grounding import something_to

if TYPE_CHECKING:
    from .nlu.analysis import Token

# Elements without which a frame cannot be executed, and the question that asks for each.
REQUIRED: dict[str, tuple[tuple[str, str], ...]] = {
    "Bringing": (("Theme", "What should I bring?"),),
    "Taking": (("Theme", "What should I take?"),),
    "Giving": (("Theme", "What should I give?"),),
    "Placing": (("Theme", "What should I put down?"), ("Goal", "Where should I put it?")),
    "Releasing": (("Theme", "What should I release?"),),
    "Motion": (("Goal", "Where should I go?"),),
    "Arriving": (("Goal", "Where should I arrive?"),),
    "Locating": (("Sought_entity", "What should I look for?"),),
    "Being_located": (("Theme", "What are you looking for?"),),
    "Cotheme": (("Cotheme", "Whom should I follow?"),),
    "Inspecting": (("Ground", "What should I inspect?"),),
    "Change_operational_state": (("Device", "Which device do you mean?"),),
    "Closure": (("Containing_object", "What should I open or close?"),),
}

# An element that fills a required one as well ("close the door": the door is the Container_portal).
_STANDS_IN: dict[tuple[str, str], tuple[str, ...]] = {
    ("Closure", "Containing_object"): ("Container_portal",),
    # "move forward 2 m", "go back", "move along the wall"
    ("Motion", "Goal"): ("Direction", "Distance", "Path", "Area"),
    ("Placing", "Goal"): ("Area",),  # "put it down"
}

# Verbs whose particle the lexical unit leaves out ("plug in the charger" -> LU "plug").
_PHRASAL = {"plug": "plug in", "pick": "pick up", "hook": "hook up"}
# "turn the radio" with no state said (on or off): say both rather than guess
_NO_STATE = {"switch": "switch on or off", "turn": "turn on or off"}
#: The basic colour terms replies use ("gray" is read as "grey")
BASIC_COLOURS = frozenset(
    ["black", "white", "grey", "red", "orange", "brown", "yellow", "green", "blue", "purple", "pink"]
)

#: verbs a Change_operational_state says as "switch on/off X"; another verb is said as it was
_SWITCH_VERBS = frozenset(
    ["switch", "turn", "put", "power", "set", "activate", "deactivate", "start", "shut"]
)

# Words that fill an object slot without naming anything: the slot still needs an answer.
_NOT_AN_OBJECT = {"me", "you", "us", "him", "her", "something", "anything", "stuff", "things", "one"}
#: answers to an open question that say yes to what it suggests, or drop it
_YES = re.compile(
    r"^(?:yes|yeah|yep|sure|ok|okay|right|correct|exactly|that one|do it)(?:\W+(?:please|robot|thanks))*\W*$",
    re.I,
)
_NO = re.compile(
    r"^(?:no|nope|never ?mind|forget (?:it|about it)|nothing|none|neither|no thanks?(?: you)?|not (?:that|this) one)"
    r"(?:\W+(?:please|robot|thanks))*\W*$",
    re.I,
)
#: where a noun phrase's own words end ("the can | on the counter")
_NOUN_PHRASE_END = re.compile(
    r"\b(?:on|in|at|near|from|with|by|under|next|of|to|beside|behind|inside|that|which)\b"
)
_OBJECT_SLOTS = {"Theme", "Sought_entity", "Device", "Containing_object", "Ground"}

_PERSON_SWAP = {"me": "you", "my": "your", "mine": "yours", "i": "you", "myself": "yourself", "you": "me"}

TurnKind = Literal["execute", "ask", "not_understood", "social"]

_CAN_DO = (
    "I can go to places, find, bring, take and put down objects, follow people, turn, and tell you "
    "where things are. Try: bring me the coffee mug."
)
# Greetings and thanks are not commands, but "Sorry, I did not understand" is the wrong answer.
_SOCIAL: tuple[tuple[re.Pattern[str], str], ...] = tuple(
    (re.compile(rf"^(?:(?:hey|ok|okay|oh)\W*\s*)?(?:{pattern})(?:\W+(?:robot|there|again|so much|a lot))*\W*$", re.I), reply)
    for pattern, reply in (
        (r"hello|hi|hey|hiya|good (?:morning|afternoon|evening)", "Hello! What can I do for you?"),
        (r"thanks?(?: you)?|thank you very much|cheers", "You are welcome."),
        (r"(?:good)?bye|see you(?: later)?|good night", "Goodbye!"),
        (r"how are you", "I am fine, thank you. What can I do for you?"),
        (r"what can you do|help", _CAN_DO),
        (r"who are you|what(?: i|')s your name|what are you", "I am the service robot of this home."),
        (r"what time is it|what(?: i|')s the time", "It is {time}."),
    )
)  # fmt: skip


def _social_reply(text: str) -> str | None:
    """The answer to a greeting, thanks or small talk ("what time is it"), else None."""
    reply = next((r for pattern, r in _SOCIAL if pattern.match(text.strip())), None)
    return None if reply is None else reply.format(time=datetime.now().strftime("%H:%M"))


# "stop", "robot, stop it now!", "cancel that": said to a moving robot these must stop it,
# whatever the parser makes of them (it reads "stop" as Change_operational_state, "stop what?")
_STOP_RE = re.compile(
    r"^(?:(?:hey|ok|okay|robot|please|no)\W*\s*)*"
    r"(?:stop|halt|freeze|abort|cancel|wait|enough|hold on|stay|don'?t move)"
    r"(?:\s+(?:it|that|this|everything|moving|following(?: me| him| her| them)?|now|there|here|right now|the task|"
    r"please|robot))*\W*$",
    re.IGNORECASE,
)

# "look left", "look to the right", "look behind you": the robot has no head to turn, so it
# turns its base (the parser reads these as Perception_active with no phenomenon, or not at all)
_LOOK_RE = re.compile(
    r"^(?:(?:hey|ok|okay|robot|please|now|can you|could you)\W*\s*)*"
    r"look\s+(?:to\s+(?:the|your)\s+)?(?P<way>left|right|back|behind(?: you)?)(?:\s+please)?\W*$",
    re.IGNORECASE,
)


# "I am thirsty": not a command, but the robot can offer what would help ("Shall I bring you
# something to drink?"); a "yes" brings it, as "bring me something to drink" would
_NEED_RE = re.compile(
    r"^(?:(?:hey|oh|robot|well)\W*\s*)*(?:i\s+am|i'm|im)\s+(?:(?:so|very|really|quite|a\s+(?:bit|little)|getting)\s+)*"
    r"(?P<need>thirsty|hungry|starving|peckish|bored)(?:\s+(?:now|robot))*\W*$",
    re.IGNORECASE,
)
_OFFERS = {"thirsty": "something to drink", "hungry": "something to eat", "starving": "something to eat",
           "peckish": "something to eat", "bored": "something to read"}  # fmt: skip
# "I would like a drink", "can I have the banana": a request for a thing, which the parser finds
# no frame in; what is wanted starts with a determiner ("I want to go" is not one)
_WANT_RE = re.compile(
    r"^(?:(?:hey|ok|okay|robot|please)\W*\s*)*"
    r"(?:i(?:\s+would|'d)\s+(?:like|love)|i\s+(?:want|need|fancy)|(?:can|could|may)\s+i\s+(?:have|get|please\s+have))"
    r"\s+(?P<thing>(?:a|an|the|some|my|something|anything)\b.*?)(?:\W+please)?\W*$",
    re.IGNORECASE,
)


def offer_for(text: str) -> str | None:
    """What the robot offers when the whole utterance says the user needs it ("I am hungry":
    "something to eat"), else None."""
    m = _NEED_RE.match(text.strip())
    return _OFFERS[m.group("need").lower()] if m else None


def wanted_thing(text: str) -> str | None:
    """The thing an utterance asks for by saying it is wanted ("I would like a drink": "a
    drink"), else None."""
    m = _WANT_RE.match(text.strip())
    return m.group("thing") if m else None


#: What may come before the verb of a command: "hey robot, please", "could you"
_COMMAND_START = re.compile(
    r"^(?:(?:hey|ok|okay|please|robot|now|then|so|and)\W+|(?:can|could|would|will)\s+you\s+)*", re.I
)


def _starts_with(text: str, verb: str) -> bool:
    """Whether `verb` is the first word of the command in `text` ("please throw the ball",
    "could you juggle"), not a word of a question or a statement ("what do you know about")."""
    start = _COMMAND_START.match(text.strip())
    rest = text.strip()[start.end() if start else 0 :]
    return rest.lower().split()[:1] == [verb.lower()]


def asks_if_seen(frame: CommandFrame) -> bool:
    """ "do you see the mug", "can you see the banana": an Inspecting whose inspector is the robot,
    by a verb of seeing, about a thing: asked of the map where the robot is, not a trip to it."""
    return (
        frame.frame == "Inspecting"
        and frame.lexical_unit in ("see", "notice", "spot")
        and (frame.get("Inspector") or "").strip().lower() == "you"
        and not frame.get("Desired_state")
    )


def look_turn(text: str) -> CommandFrame | None:
    """ "look left" as the turn it asks for (``Change_direction``), else None."""
    m = _LOOK_RE.match(text.strip())
    if m is None:
        return None
    way = m.group("way").lower()
    return CommandFrame("Change_direction", {"Direction": "around" if way.startswith("behind") else way},
                        lexical_unit="turn")  # fmt: skip


_YES_NO_COLOUR = re.compile(
    rf"^(?:robot\W+)?(?:is|are)\s+(?P<item>(?:the|my|your|this|that)\s+.+?)\s+"
    rf"(?P<colour>{'|'.join(sorted(BASIC_COLOURS | {'gray'}))})\W*$",
    re.I,
)


_WHAT_IS_IT_AT = re.compile(
    r"^(?:robot\W+)?what(?:'s|\s+is|\s+are)\s+(?P<theme>(?:the|my|your)\s+.+?)\s+"
    r"(?:next to|close to|near|on top of|on|under|behind|beside|by|in|inside)\W*$",
    re.I,
)


def _whole(pattern: re.Pattern[str], text: str) -> re.Match[str] | None:
    """`pattern` matched against a whole utterance, its spaces made single."""
    return pattern.match(" ".join(text.split()))


def where_question(text: str) -> CommandFrame | None:
    """ "what is the mug next to?", "what is the banana on?" as the Being_located they ask
    (where the thing is), else None. The parser reads them as a Being_located of "what" at
    "next", or a Being_in_category of "what" and "the banana on"."""
    m = _whole(_WHAT_IS_IT_AT, text)
    return (
        None if m is None else CommandFrame("Being_located", {"Theme": m.group("theme")}, lexical_unit="be")
    )


# "show me the kitchen", "show me where the banana is": HuRIC has no "show"; the robot leads the
# user there, or says where it is
_SHOW_RE = re.compile(
    r"^(?:(?:hey|ok|okay|robot|please|can you|could you|would you)\W*\s*)*show me\s+"
    r"(?:where\s+(?P<where>.+?)\s+(?:is|are)|the way to\s+(?P<way>.+?)|(?P<thing>(?:the|my|your|a|an)\s.+?))"
    r"(?:\W+please)?\W*$",
    re.IGNORECASE,
)


def show_request(text: str) -> CommandFrame | None:
    """ "show me the kitchen" as the Bringing that leads the user there ("take me to the
    kitchen"), "show me where the banana is" as the Being_located it asks; else None."""
    m = _whole(_SHOW_RE, text)
    if m is None:
        return None
    if m.group("where"):
        return CommandFrame("Being_located", {"Theme": m.group("where")}, lexical_unit="be")
    place = m.group("way") or m.group("thing")
    return CommandFrame("Bringing", {"Theme": "me", "Goal": f"to {place}"}, lexical_unit="take")


def colour_question(text: str) -> CommandFrame | None:
    """ "is the banana yellow?" as the Being_in_category it asks (the Item and its colour),
    else None. The parser reads it as a Being_located of "the banana yellow", a Being_in_category
    with the thing inside the Category, or nothing at all ("is the coffee can gray": "gray" taken
    for a verb), so the utterance as a whole settles it."""
    m = _YES_NO_COLOUR.match(text.strip())
    if m is None:
        return None
    return CommandFrame("Being_in_category", {"Item": m.group("item"), "Category": m.group("colour").lower()},
                        lexical_unit="be")  # fmt: skip


# where one clause of a compound command ends and the next begins: "look left and then go to
# the kitchen", "go to the kitchen, then look to the right"
_CLAUSE_BREAK_RE = re.compile(
    r"\s*(?:,\s*)?\b(?:and(?:\s+then)?|then|after\s+that|and\s+after\s+that)\b\s*|\s*,\s*"
)


def look_clauses(text: str, frames: tuple[CommandFrame, ...]) -> tuple[CommandFrame, ...]:
    """`frames` with each "look <direction>" clause of a compound command as its turn, in its
    place: "look to the left and then go to the kitchen" -> turn left, then go. The parser
    reads such a clause as a Perception_active with a stray phenomenon ("to the"), or not at
    all ("look left and ..."), or as a Locating with nothing sought: a clause that is only
    "look <direction>" evokes no frame but the turn, so whatever the parser found in it gives
    way. A frame is placed by where its lexical unit is said."""
    cuts = [0]
    for m in _CLAUSE_BREAK_RE.finditer(text):
        cuts += [m.start(), m.end()]
    cuts.append(len(text))
    clauses = [(cuts[k], cuts[k + 1]) for k in range(0, len(cuts) - 1, 2)]
    looks: list[tuple[int, int, CommandFrame]] = []
    for a, b in clauses:
        turn = look_turn(text[a:b]) if b > a else None
        if turn is not None:
            looks.append((a, b, turn))
    if not looks or len(clauses) < 2:
        return frames
    lowered = text.lower()
    placed: list[tuple[int, int, CommandFrame]] = []
    at = 0
    for order, frame in enumerate(frames):
        found = lowered.find(frame.lexical_unit.lower(), at) if frame.lexical_unit else -1
        where = found if found >= 0 else at
        at = where + 1 if found >= 0 else at
        if found >= 0 and any(a <= where < b for a, b, _ in looks):
            continue  # the clause's own (mis)reading
        placed.append((where, order, frame))
    placed += [(a, -1, turn) for a, _b, turn in looks]
    return tuple(frame for _where, _order, frame in sorted(placed, key=lambda p: (p[0], p[1])))


def _words(text: str) -> frozenset[str]:
    return frozenset(text.split())


# Where a noun phrase's head ends: "a bed with two lamps" (bed), "the book that is on the table".
_AFTER_HEAD = _words(
    "with of on in at from near next under behind beside by for to into inside facing that which who where "
    "whose"
)
_QUANTITY = re.compile(r"^(?:a lot|lots|plenty|a couple|a number|a few|a bunch)\s+of\s+")
_PLURAL_WORDS = _words(
    "you we they them these those both many several few people children men women feet teeth mice"
)
_COUNTS = _words("two three four five six seven eight nine ten eleven twelve twenty dozen")


def be_for(subject: str) -> str:
    """ "is" or "are" for a noun phrase, by its head: "the keys", "my glasses", "the mug and the
    cup", "two sinks" -> "are"; "a bed with two lamps", "a pack of napkins" -> "is"."""
    text = subject.lower().strip()
    if _QUANTITY.match(text):
        return "are"  # "a lot of couches"
    words = text.split()
    if not words:
        return "is"
    if "and" in words:
        return "are"
    head = next((k for k, w in enumerate(words) if k > 0 and w in _AFTER_HEAD), len(words))
    words = words[:head]
    first, last = words[0], words[-1]
    if (
        last in _PLURAL_WORDS
        or first in _PLURAL_WORDS
        or first in _COUNTS
        or (first.isdigit() and first != "1")
    ):
        return "are"
    return "are" if last.endswith("s") and not last.endswith(("ss", "us", "is")) and len(last) > 3 else "is"


# "what are you holding", "what do you have in your hand": asked of the robot's hand, not the map
_HOLDING_RE = re.compile(
    r"^(?:(?:hey|ok|okay|robot|please|so)\W*\s*)*"
    r"(?:what(?: i|')s in your (?:hand|hands|gripper)|what (?:are|do) you (?:holding|carrying|hold|carry|have in your (?:hand|hands|gripper))"
    r"|are you (?:holding|carrying) (?:anything|something)|do you have (?:anything|something) in your (?:hand|hands|gripper))"
    r"(?:\s+(?:now|right now|robot))*\W*$",
    re.IGNORECASE,
)


def asks_what_is_held(text: str) -> bool:
    """Whether an utterance asks what the robot holds ("what are you holding?")."""
    return _whole(_HOLDING_RE, text) is not None


# "what rooms are there", "which things do you know", "what can you bring me": asked of what the
# map holds as a whole (the parser reads them as a Being_in_category of "there", or not at all)
_INVENTORY_RE = re.compile(
    r"^(?:(?:hey|ok|okay|robot|please|so|and)\W*\s*)*(?:(?:can|could) you (?:tell me|say) )?"
    r"(?:(?:what|which) (?P<kind>rooms?|areas?|places?|furniture|pieces of furniture|objects?|things?) "
    r"(?:are there|are (?:there )?in (?:the|this|your|my) (?:house|home|flat|apartment|map)"
    r"|(?:do|can) you (?:know(?: of| about)?|see|find)|(?:are|is) (?:on|in) your map"
    r"|does (?:the|your) map (?:have|know)|have you (?:seen|found|mapped)|exist)"
    r"|what (?:things |objects )?(?P<bring>can you (?:bring|get|fetch|give)(?: me| to me| for me)?))"
    r"(?:\s+(?:now|here|robot))*\W*$",
    re.IGNORECASE,
)
_INVENTORY_KINDS = {"room": "areas", "area": "areas", "place": "places", "furniture": "furniture",
                    "pieces of furniture": "furniture", "object": "things", "thing": "things"}  # fmt: skip


def inventory_question(text: str) -> str | None:
    """What kind of thing an utterance asks the map to list ("which rooms do you know": "areas";
    "places", "furniture", "things"; "what can you bring me": "bring"), else None."""
    m = _whole(_INVENTORY_RE, text)
    if m is None:
        return None
    if m.group("bring"):
        return "bring"
    kind = m.group("kind").lower()
    return _INVENTORY_KINDS.get(kind) or _INVENTORY_KINDS[kind.removesuffix("s")]


# "what are you doing", "are you busy": asked of the robot's task, not the map
_DOING_RE = re.compile(
    r"^(?:(?:hey|ok|okay|robot|so|and)\W*\s*)*(?:what are you doing|what are you up to|where are you going"
    r"|what(?: i|')s going on|(?P<busy>are you busy)|(?P<done>are you (?:done|finished)|have you finished)"
    r"|what(?: i|')s your task)(?:\s+(?:now|right now|robot))*\W*$",
    re.IGNORECASE,
)
# "what did you say", "pardon?": the robot's last reply, again
_REPEAT_RE = re.compile(
    r"^(?:(?:sorry|excuse me|what|robot)\W*\s*)*(?:what did you (?:just )?say|(?:can|could|would) you (?:please )?"
    r"(?:repeat|say) (?:that|it)(?: again)?|repeat(?: that| it)?|say (?:that|it) again|pardon(?: me)?|come again)"
    r"(?:\W+please)?\W*$",
    re.IGNORECASE,
)


def asks_what_doing(text: str) -> Literal["doing", "busy", "done"] | None:
    """How an utterance asks what the robot is doing: "doing" ("what are you doing"), "busy"
    ("are you busy": yes or no), "done" ("are you done": no or yes); None where it does not."""
    m = _whole(_DOING_RE, text)
    if m is None:
        return None
    return "busy" if m.group("busy") else "done" if m.group("done") else "doing"


def asks_to_repeat(text: str) -> bool:
    """Whether an utterance asks the robot to say its last reply again ("what did you say")."""
    return _whole(_REPEAT_RE, text) is not None


def progressive(fragment: str) -> str:
    """ "bring the mug to you" -> "bringing the mug to you" (a :func:`describe` fragment, said
    of what is being done)."""
    verb, _, rest = fragment.partition(" ")
    if verb in _DOUBLED:
        ing = verb + verb[-1] + "ing"
    elif verb.endswith("e") and not verb.endswith(("ee", "ye", "oe")) and len(verb) > 2:
        ing = verb[:-1] + "ing"
    else:
        ing = verb + "ing"
    return f"{ing} {rest}".strip()


_DOUBLED = frozenset(["put", "get", "sit", "stop", "run", "set", "cut", "shut", "drop", "grab", "plug"])


def is_stop(text: str) -> bool:
    """Whether an utterance only tells the robot to stop what it is doing."""
    return _whole(_STOP_RE, text) is not None


def second_person(text: str) -> str:
    """Turn the speaker's words around: "my keys" -> "your keys", "me" -> "you"."""
    return re.sub(
        r"\b(me|my|mine|i|myself|you)\b",
        lambda m: _PERSON_SWAP[m.group(0).lower()],
        text,
        flags=re.IGNORECASE,
    )


#: The Item of a colour question ("what colour is the mug": Item "what colour")
_COLOUR_ASKED = re.compile(r"(?:what|which)\s+colou?rs?", re.IGNORECASE)


def asks_colour(item: str) -> bool:
    """Whether a Being_in_category's Item asks for a colour ("what colour", "which color")."""
    return _COLOUR_ASKED.fullmatch(item.strip()) is not None


def describe(frame: CommandFrame) -> str:
    """What the robot will do, as a sentence fragment ("bring the coffee mug to you")."""
    e = {k: second_person(v) for k, v in frame.items}
    theme = e.get("Theme", "it")
    name = frame.frame
    if name in ("Bringing", "Taking") and guides(frame):  # "take me to the laundry room"
        return f"take {theme} {_with_prep(e.get('Goal', ''), 'to')}"
    if name in ("Bringing", "Giving"):
        to = e.get("Beneficiary") or e.get("Recipient") or e.get("Goal")
        src = e.get("Source")
        text = f"bring {theme}"
        if src:
            text += f" from {_strip_prep(src)}"
        if to:
            place = _strip_prep(to, (*_PREPOSITIONS, "for "))  # "fetch the laptop for me": to you
            # "bring the banana here": no "to" before an adverb of place
            text += (
                f" {place}"
                if place.lower() in ("here", "there", "over here", "over there")
                else f" to {place}"
            )
        return text
    if name == "Taking":
        src = e.get("Source")
        return f"take {theme}" + (f" from {_strip_prep(src)}" if src else "")
    if name == "Placing":
        if not e.get("Goal") and (e.get("Area") or "").strip().lower() == "back":
            return f"put {theme} back"  # where it was taken from
        return f"put {theme} {_with_prep(e.get('Goal', 'down'), 'on')}"
    if name == "Releasing":
        return f"release {theme}"
    verb = frame.lexical_unit if frame.lexical_unit in ("come", "move", "go", "drive", "walk") else "move"
    if name == "Motion" and not e.get("Goal") and (e.get("Direction") or e.get("Distance")):
        return " ".join(x for x in (verb, e.get("Direction", "forward"), e.get("Distance", "")) if x)
    if name == "Motion" and not e.get("Goal") and (e.get("Path") or e.get("Area")):  # "move along the wall"
        return f"{verb} {e.get('Path') or e.get('Area')}"
    if name in ("Motion", "Arriving") and (e.get("Goal") or "").lower() in ("here", "over here"):
        return "come to you"  # "come here"
    if name in ("Motion", "Arriving"):
        return f"go {_with_prep(e.get('Goal', 'there'), 'to')}"
    if name == "Locating":
        return f"look for {_strip_prep(e.get('Sought_entity', 'it'), ('for ',))}"
    if name == "Being_located":
        where = e.get("Location") or e.get("Place")
        be = be_for(theme)
        if where and theme.strip().lower() in ("what", "which", "anything", "something"):
            return f"tell you what is {where}"  # "what is on the table"
        # "is the mug in the kitchen" / "there is a cup on the table": check it in the map
        # "where are you" (persons swapped), "where is the robot"
        if theme.lower() == "me" or asks_about_robot(frame):
            return "tell you where I am"
        if theme.lower() in ("who", "anybody", "anyone"):  # "who is in the room"
            return f"tell you who is {where}" if where else "tell you who is here"
        if theme.lower().startswith("how many "):  # "how many chairs are in the dining room"
            return (
                f"tell you {theme} {be} {where}"
                if where and where != "there"
                else f"tell you {theme} there {be}"
            )
        return f"check whether {theme} {be} {where}" if where else f"tell you where {theme} {be}"
    if name == "Cotheme":
        return f"follow {e.get('Cotheme', 'you')}"
    if name == "Change_direction":
        angle = (e.get("Angle") or "").strip()
        by = "" if not angle else f" {angle}" if angle.lower().startswith("by ") else f" by {angle}"
        return f"turn {e.get('Direction', 'around' if not angle else '')}".rstrip() + by
    if name == "Inspecting":
        ground, state = e.get("Ground", "it"), (e.get("Desired_state") or "").strip()
        if state:  # "check if the oven is on"
            verb = "" if state.split()[0].lower() in ("is", "are") else f"{be_for(ground)} "
            return f"check whether {ground} {verb}{state}"
        if ground.split()[:1] and ground.split()[0].lower() in ("on", "in", "at", "inside", "under"):
            return f"tell you what is {ground}"  # "what can you see on the dining table"
        if asks_if_seen(frame):  # "do you see the mug"
            return f"tell you where {ground} {be_for(ground)}"
        return f"inspect {ground}"
    if name == "Change_operational_state":
        state = e.get("Operational_state", "")
        device = e.get("Device", "it")
        verb = frame.lexical_unit
        if state and verb and verb not in _SWITCH_VERBS:
            return f"{verb} {state} {device}"  # "sit on the couch", read as a switching: said as it was
        if state and device.lower() in _PRONOUNS:  # "switch it on", not "switch on it"
            return f"switch {device} {state}"
        if state:
            return f"switch {state} {device}"
        verb = frame.lexical_unit or "switch"
        return f"{_NO_STATE.get(verb, verb)} {device}"
    if name == "Closure":
        thing = e.get("Containing_object") or e.get("Container_portal") or "it"
        verb = frame.lexical_unit if frame.lexical_unit in _CLOSURE_VERBS else "open or close"
        return f"{verb} {thing}"
    if name == "Perception_active":
        return f"look {_with_prep(e.get('Phenomenon', 'around'), 'at')}"
    if name == "Being_in_category":
        item, category = e.get("Item"), e.get("Category")
        if not (item and category):
            return "tell you what it is"
        if item.strip().lower() == "what":  # "what is the mug"
            return f"tell you what {category} {be_for(category)}"
        if asks_colour(item):  # "what colour is the mug"
            return f"tell you what colour {category} {be_for(category)}"
        # asked ("is this the kitchen?"); what the user tells is acknowledged instead (told_clause)
        return f"tell you whether {item} {be_for(item)} {category}"
    # Attaching, Manipulation and anything else: the verb the user said and its elements
    said = [v for k, v in e.items() if k not in ("Agent", "Manner")]
    if frame.lexical_unit:
        return " ".join([_PHRASAL.get(frame.lexical_unit, frame.lexical_unit), *said])
    return f"carry out the {name.replace('_', ' ').lower()} command" + (f" on {said[0]}" if said else "")


_CLOSURE_VERBS = {"open", "close", "shut", "lock", "unlock", "lower", "raise", "seal"}


_PREPOSITIONS = ("to ", "into ", "onto ", "on ", "in ", "at ", "from ", "near ", "towards ", "inside ")
# Words that already say how to get somewhere: "go straight to", "go next to", "go over to".
_RELATION_START = _words(
    "to into onto on in at from near towards toward inside over straight next close behind beside by along "
    "through around across past up down out outside away under left right forward back"
)
_PRONOUNS = frozenset(["it", "them", "this", "that", "these", "those", "him", "her"])


def _strip_prep(text: str, preps: tuple[str, ...] = _PREPOSITIONS) -> str:
    lower = text.lower()
    for prep in preps:
        if lower.startswith(prep) and len(text) > len(prep):
            return text[len(prep) :]
    return text


def _with_prep(text: str, default: str) -> str:
    words = text.lower().split()
    if (
        not words
        or words[0] in _RELATION_START
        or words[0] in ("there", "here", "home")
        or text.lower().startswith("in front")
    ):
        return text
    return f"{default} {text}"


# "bring me the mug" - "and the banana": the command before, again, with what is added in place
# of what it named ("what about the book?", "the book too", "and then to the kitchen")
_ALSO_RE = re.compile(
    r"^(?:(?:and|also|plus)\s+(?:also\s+|then\s+)?|(?:what|how)\s+about\s+)(?P<a>.+?)(?:\s+(?:too|as well|also))?"
    r"(?:\W+please)?\W*$|^(?P<b>.+?)\s+(?:too|as well)(?:\W+please)?\W*$",
    re.IGNORECASE,
)
_PLACE_SLOTS = ("Goal", "Location", "Place", "Source", "Area")


def also_phrase(text: str) -> str | None:
    """What an utterance adds to the command before ("and the banana": "the banana"), else None."""
    m = _whole(_ALSO_RE, text)
    what = None if m is None else (m.group("a") or m.group("b"))
    if not what or what.lower() in _NOT_AN_OBJECT or what.lower() in _PRONOUNS:
        return None  # "me too", "and it"
    return what


def again_with(
    frames: Sequence[CommandFrame], what: str, *, is_place: Callable[[str], bool] | None = None
) -> tuple[CommandFrame, ...]:
    """`frames` again with `what` in place of the thing they named first ("bring me the mug" +
    "the banana": bring me the banana; "take the mug and bring it to me": "it" stays, and is the
    banana), or of their last place where they named no thing or `what` starts with a
    preposition or names a place (`is_place`, which a map answers: "is the mug in the kitchen"
    + "the living room": is the mug in the living room); () where they named neither."""
    said_prep = f"{what.lower().split()[0]} " in _PREPOSITIONS
    place = said_prep or (is_place is not None and is_place(what))
    named = [
        v
        for f in frames
        for k, v in f.items
        if k in _OBJECT_SLOTS
        and v.strip().lower() not in _NOT_AN_OBJECT
        and v.strip().lower() not in _PRONOUNS
        and not _WH.match(v.strip().lower())
    ]
    if named and not place:
        return tuple(f.with_elements([(k, what if v == named[0] else v) for k, v in f.items]) for f in frames)
    slots = [(i, k) for i, f in enumerate(frames) for k, v in f.items if k in _PLACE_SLOTS and v.strip()]
    if not slots:
        return ()
    i, slot = slots[-1]
    old = frames[i].get(slot) or ""
    prep = old.split()[0] if f"{old.lower().split()[0]} " in _PREPOSITIONS else ""
    new = what if said_prep or not prep else f"{prep} {what}"
    return tuple(
        f.with_elements([(k, new if (j, k) == (i, slot) else v) for k, v in f.items]) if j == i else f
        for j, f in enumerate(frames)
    )


def asks_about_robot(frame: CommandFrame) -> bool:
    """ "where are you", "where is the robot": the robot is the Theme asked about (not an object
    still to be named)."""
    theme = (frame.get("Theme") or "").strip().lower()
    return frame.frame == "Being_located" and theme in ("you", "yourself", "robot", "the robot")


def guides(frame: CommandFrame) -> bool:
    """ "take me to the kitchen": the user is the one to be taken there."""
    theme = (frame.get("Theme") or "").strip().lower()
    return theme in ("me", "us") and bool(frame.get("Goal")) and not frame.get("Beneficiary")


@dataclass(frozen=True)
class DialogueTurn:
    """The manager's answer to one utterance: what to say, and the frames to execute now."""

    kind: TurnKind
    reply: str
    frames: tuple[CommandFrame, ...] = ()
    missing: tuple[str, ...] = ()


@dataclass
class DialogueManager:
    """Keeps the one open question of a conversation (a frame waiting for an argument), with
    the frames said around it: the answer resumes the whole command ("go to the kitchen and
    bring me" - "What should I bring?" - "the mug": both are done)."""

    pending: CommandFrame | None = None
    pending_element: str | None = None
    pending_before: tuple[CommandFrame, ...] = ()
    pending_after: tuple[CommandFrame, ...] = ()
    pending_suggestion: str | None = None  # what a "yes" answers ("Do you mean the water bottle?")
    pending_question: str = ""
    history: list[tuple[str, str]] = field(default_factory=list)
    # the frames of the last command carried out: "and the banana" says it again, of the banana
    last_frames: tuple[CommandFrame, ...] = ()
    # whether a phrase names a place rather than a thing (the console's map answers it)
    is_place: Callable[[str], bool] | None = field(default=None, repr=False)

    def respond(
        self,
        text: str,
        frames: tuple[CommandFrame, ...] | list[CommandFrame],
        *,
        unknown_verbs: Sequence[str] = (),
    ) -> DialogueTurn:
        """Answer an utterance given the frames the parser found in it (and, where it found
        none, the verbs it did not know: "Sorry, I do not know how to throw.")."""
        frames = tuple(frames)
        # the whole utterance settles these: "look left", "is the banana yellow", "what is the mug on"
        look = look_turn(text) or colour_question(text) or where_question(text) or show_request(text)
        if look is not None:
            frames = (look,)
        elif frames:
            frames = look_clauses(text, frames)  # "look left and then go to the kitchen"
        social = _social_reply(text)  # the whole utterance is small talk: whatever the parse
        if social is not None:  # "hello", "thank you": answered, and an open question stays open
            self.history.append((text, social))
            return DialogueTurn("social", social)
        offer = offer_for(text)
        if offer is not None:  # "I am thirsty": "Shall I bring you something to drink?"
            question = f"Shall I bring you {offer}?"
            self.ask(_BRING_ME, "Theme", suggestion=offer, question=question)
            self.history.append((text, question))
            return DialogueTurn("ask", question, missing=("Theme",))
        wanted = wanted_thing(text)
        if wanted is not None and self.pending is not None:
            text, frames = wanted, ()  # "Which would you like: ...?" - "I would like the banana"
        elif wanted is not None and not frames:  # "can I have something to eat"
            frames = (_BRING_ME.with_elements({"Beneficiary": "me", "Theme": wanted}),)
        also = also_phrase(text) if not frames and self.pending is None and self.last_frames else None
        if also is not None:  # "bring me the mug" - "and the banana"
            frames = again_with(self.last_frames, also, is_place=self.is_place)
        before: tuple[CommandFrame, ...] = ()
        after: tuple[CommandFrame, ...] = ()
        if not frames and self.pending is not None and _NO.match(text.strip()):
            self.clear()  # "never mind": the question and its command are dropped
            turn = DialogueTurn("social", "OK, I will not do it.")
            self.history.append((text, turn.reply))
            return turn
        if not frames and self.pending is not None and _YES.match(text.strip()):
            if self.pending_suggestion is None:  # "What should I bring?" - "yes": asked again
                turn = DialogueTurn("ask", self.pending_question or "Please say it again.")
                self.history.append((text, turn.reply))
                return turn
            text = self.pending_suggestion
        if not frames and self.pending is not None and text.strip():
            frames = (self._fill_pending(text.strip()),)
            before, after = self.pending_before, self.pending_after  # already read as said
        elif frames:
            self.clear()
        # "throw away the banana": say what was not understood, where a command starts with it
        if not frames and any(_starts_with(text, v) for v in unknown_verbs):
            verbs = list(dict.fromkeys(v.lower() for v in unknown_verbs))
            said = verbs[0] if len(verbs) == 1 else f"{', '.join(verbs[:-1])} or {verbs[-1]}"
            turn = DialogueTurn("not_understood", f"Sorry, I do not know how to {said}. {_CAN_DO}")
            self.history.append((text, turn.reply))
            return turn
        if not frames:
            turn = DialogueTurn("not_understood", "Sorry, I did not understand. Could you say it again?")
            self.history.append((text, turn.reply))
            return turn
        if also is None:  # (a command said again was read so when it was first said)
            frames = _elided(tuple(_normalise(f, text) for f in _fold(frames)))
            frames = pro_form_antecedents(text, frames)  # "i need a mug, bring me one"
            frames = tuple(f.with_mood("statement") if _is_statement(f, text) else f for f in frames)
        frames = (*before, *frames, *after)
        for k, frame in enumerate(frames):
            if frame.mood == "statement" or guides(frame) or asks_about_robot(frame):
                continue  # told, not asked; "take me to X"; "where are you"
            missing = [(el, q) for el, q in REQUIRED.get(frame.frame, ()) if not _filled(frame, el)]
            if missing:
                question = missing[0][1]
                if frame.frame == "Closure" and frame.lexical_unit in _CLOSURE_VERBS:
                    question = f"What should I {frame.lexical_unit}?"  # not "open or close"
                self.ask(frame, missing[0][0], before=frames[:k], after=frames[k + 1 :], question=question)
                turn = DialogueTurn("ask", question, missing=tuple(el for el, _ in missing))
                self.history.append((text, turn.reply))
                return turn
        self.clear()
        self.last_frames = frames
        turn = DialogueTurn("execute", confirmation(frames), frames=frames)
        self.history.append((text, turn.reply))
        return turn

    def ask(
        self,
        frame: CommandFrame,
        element: str,
        *,
        before: tuple[CommandFrame, ...] = (),
        after: tuple[CommandFrame, ...] = (),
        suggestion: str | None = None,
        question: str = "",
    ) -> None:
        """Wait for the user to say `element` of `frame`, to do `before`, it and `after` then
        (the executor asks too: "Which can do you mean: the tomato soup can or the coffee can?")."""
        self.pending, self.pending_element = frame, element
        self.pending_before, self.pending_after = tuple(before), tuple(after)
        self.pending_suggestion, self.pending_question = suggestion, question

    def clear(self) -> None:
        """Drop the open question, if any."""
        self.pending = self.pending_element = self.pending_suggestion = None
        self.pending_question = ""
        self.pending_before = self.pending_after = ()

    def _fill_pending(self, answer: str) -> CommandFrame:
        """The pending frame with the element asked for set to the user's answer; "one" in an
        answer to "which can" stands for the can ("the red one" -> "the red can")."""
        assert self.pending is not None and self.pending_element is not None
        elements = dict(self.pending.items)
        said = re.sub(r"(?:\W+(?:please|thanks|thank you))+\W*$|[.!?]+$", "", answer, flags=re.IGNORECASE)
        said = re.sub(r"^(?:please|ok|okay|well)\W+", "", said, flags=re.IGNORECASE) or said
        was = elements.get(self.pending_element) or ""  # "the can", "to the chair"
        asked = re.findall(r"[a-z]+", _NOUN_PHRASE_END.split(_strip_prep(was.lower()))[0])
        if asked and asked[-1] not in _NOT_AN_OBJECT and re.search(r"\bones?\b", said, re.IGNORECASE):
            said = re.sub(r"\bones?\b", asked[-1], said, flags=re.IGNORECASE)
        before = was.split()
        first = (said.split() or [""])[0].lower()
        if before and f"{before[0].lower()} " in _PREPOSITIONS and f"{first} " not in _PREPOSITIONS:
            said = f"{before[0]} {said}"  # "on the table" - "the coffee table": on the coffee table
        elements[self.pending_element] = said
        return self.pending.with_elements(elements)


#: what an offer or a wish brings ("Shall I bring you something to drink?" - "yes")
_BRING_ME = CommandFrame("Bringing", {"Beneficiary": "me"}, lexical_unit="bring")


def _filled(frame: CommandFrame, element: str) -> bool:
    for name in (element, *_STANDS_IN.get((frame.frame, element), ())):
        text = (frame.get(name) or "").strip().lower()
        if text and not (element in _OBJECT_SLOTS and text in _NOT_AN_OBJECT):
            return True
    return False


_WHERE_ASKED = re.compile(
    r"^(?P<theme>.+?)\s+(?P<where>(?:in|on|at|inside|under|near)\s+(?:the|my|your)\s+.+)$"
)


def _normalise(frame: CommandFrame, text: str = "") -> CommandFrame:
    """`frame` as the replies and the executor need it, where the parse of `text` would mislead
    them: "bring me" with "me" as the Theme (it is the Beneficiary); "is the mug in the kitchen"
    with the place inside the Theme (it is the Location asked about); "what is there", "how
    many chairs are there", "where did you put the book", "what do you see" and "look around"
    read as the question they ask of the map. Each case is commented where it is handled."""
    wanted, slot = something_to(text), "Sought_entity" if frame.frame == "Locating" else "Theme"
    if (
        frame.frame in ("Bringing", "Taking", "Giving", "Locating", "Being_located")
        and wanted
        and (frame.get(slot) or "").strip().lower() in ("something", "anything")
    ):  # "bring me something to drink" with "to drink" read as the Goal, or left out: the kind
        # of thing asked for (and then what the rest of the sentence says of it)
        elements = {k: v for k, v in frame.items if not (k != slot and _inside(v.lower(), wanted))}
        elements[slot] = wanted
        return _normalise(frame.with_elements(elements), text)
    if frame.frame == "Being_located" and not frame.get("Location"):
        asked = re.sub(r"^(?:robot|please|\W)+", "", text.strip().lower())
        m = _WHERE_ASKED.match(frame.get("Theme") or "")
        if m and asked.split()[:1] in (["is"], ["are"]):
            elements = {k: v for k, v in frame.items if k != "Theme"}
            elements.update(Theme=m.group("theme"), Location=m.group("where"))
            return frame.with_elements(elements)
        this = re.fullmatch(r"(?:is|are)\s+(this|that|it|here)\s+(.+?)\W*", asked)
        if this and (frame.get("Theme") or "").strip().lower() in (this.group(1), ""):
            # "is this the kitchen" with "the kitchen" left out of the parse: the question it asks
            return CommandFrame(
                "Being_in_category", {"Item": this.group(1), "Category": this.group(2)}, lexical_unit="be"
            )
        here = re.fullmatch(r"(?:what|who)(?:'s| is| are)?\s+(?:in\s+)?(here|there)\W*", asked)
        if here and (frame.get("Theme") or "").strip().lower() in ("what", "who"):
            # "what is here" with the place left out of the parse: what is at the robot's place
            return frame.with_elements([*frame.items, ("Location", here.group(1))])
    bare = (frame.get("Location") or "").strip().lower()
    if frame.frame == "Being_located" and f"{bare} " in _PREPOSITIONS:
        # "what is in here" with "here" left out of the Location ("in"): the place it names
        m = re.search(rf"\b{re.escape(bare)}\s+(here|there)\b", text.lower())
        if m:
            return frame.with_elements([(k, m.group(0) if k == "Location" else v) for k, v in frame.items])
    if frame.frame == "Being_located" and (frame.get("Location") or "").strip().lower() in ("there", "here"):
        # "is there a banana in the kitchen": "there" is the expletive; the place follows the Theme
        said = " ".join(text.lower().split())
        theme = (frame.get("Theme") or "").strip().lower()
        m = re.search(
            rf"\b{re.escape(theme)}\s+((?:in|on|at|inside|under|near|next to|behind)\s+.+?)\W*$", said
        )
        if theme and m:
            return frame.with_elements([(k, m.group(1) if k == "Location" else v) for k, v in frame.items])
    if (
        frame.frame == "Being_in_category"
        and (frame.get("Item") or "").strip().lower() in ("what", "who")
        and (frame.get("Category") or "").strip().lower() in ("there", "here")
    ):  # "what is there": what is at a place, not what kind of thing "there" is
        return CommandFrame(
            "Being_located",
            {"Theme": frame.get("Item") or "", "Location": frame.get("Category") or ""},
            lexical_unit=frame.lexical_unit,
        )
    thing = frame.get("Theme") or frame.get("Containing_object")
    if (
        frame.frame in ("Placing", "Closure", "Taking", "Bringing", "Releasing")
        and thing
        and re.match(r"^\W*where\s+(?:did|have|has|do)\b", text.strip(), re.I)
    ):  # "where did you put the book": where the book is now
        return CommandFrame("Being_located", {"Theme": thing}, lexical_unit="be")
    asked = (frame.get("Item") or frame.get("Theme") or "").strip()
    if frame.frame in ("Being_in_category", "Being_located") and asked.lower().startswith("how many "):
        # "how many chairs are there (in the dining room)": a count, of what is where
        where = frame.get("Location") or frame.get("Category") or ""
        return CommandFrame("Being_located", {"Theme": asked, "Location": where} if where else {"Theme": asked},
                            lexical_unit="be")  # fmt: skip
    if (
        frame.frame == "Locating" and not frame.items and re.search(r"\blook(?:ing)?\s+around\b", text, re.I)
    ):  # "go to the couch and look around": nothing sought, a look at the place
        return CommandFrame("Perception_active", lexical_unit="look")
    if (
        frame.frame in ("Inspecting", "Perception_active")
        and re.match(
            r"^\W*(?:(?:can|could|would|will)\s+you\s+)?(?:please\s+)?(?:tell\s+me\s+)?what\b",
            text.strip(),
            re.I,
        )
        and all(v.strip().lower() == "you" for _, v in frame.items)
    ):  # "what do you see", "tell me what you see": look around, nothing to inspect named
        return CommandFrame("Perception_active", lexical_unit="see")
    if frame.frame == "Being_in_category" and not frame.get("Item"):
        # "is this the kitchen": the parser left the item inside the Category
        m = re.match(r"^(this|that|it|here)\s+(.+)$", (frame.get("Category") or "").strip(), re.I)
        if m:
            return frame.with_elements({"Item": m.group(1), "Category": m.group(2)})

    if frame.frame == "Change_direction" and not frame.get("Angle"):
        # "rotate 90 degrees" with the angle labelled as another element
        angle = next((k for k, v in frame.items if _DEGREES.search(v)), None)
        if angle is not None:
            return frame.with_elements([("Angle" if k == angle else k, v) for k, v in frame.items])
    theme = (frame.get("Theme") or "").strip().lower()
    if (
        frame.frame in ("Bringing", "Giving")
        and theme in ("me", "us")
        and not frame.get("Beneficiary")
        and not (frame.frame == "Bringing" and frame.get("Goal"))
    ):  # but "take me to the kitchen" guides the user there
        elements = {k: v for k, v in frame.items if k != "Theme"}
        elements["Beneficiary"] = frame.get("Theme") or theme
        return frame.with_elements(elements)
    area = frame.get("Area") or ""
    if (
        frame.frame == "Motion"
        and not (frame.get("Goal") or frame.get("Direction"))
        and _DIRECTION_WORD.search(area)
    ):
        # "move a little bit to the right": a direction, not a region to move about in
        return frame.with_elements([("Direction" if k == "Area" else k, v) for k, v in frame.items])
    return frame


_DEGREES = re.compile(r"\bdegrees?\b", re.I)
_DIRECTION_WORD = re.compile(r"\b(?:left|right|forwards?|backwards?|back|ahead|straight)\b", re.I)


def confirmation(frames: tuple[CommandFrame, ...] | list[CommandFrame]) -> str:
    """What the robot says on understanding these frames: what it was told is acknowledged
    ("OK, you are thirsty."), what it will do is confirmed ("I will bring ...")."""
    told = " and ".join(told_clause(f) for f in frames if f.mood == "statement")
    plan = " and then ".join(describe(f) for f in frames if f.mood != "statement")
    return " ".join([*([f"OK, {told}."] if told else []), *([f"I will {plan}."] if plan else [])])


def told_clause(frame: CommandFrame) -> str:
    """What the user told the robot, from the robot's side: "some bread is on the desk", "I am
    in the kitchen", "there is a bed with two lamps"."""
    if frame.frame == "Being_in_category":
        subject, what = frame.get("Item"), frame.get("Category")
    else:
        subject, what = frame.get("Theme"), frame.get("Location") or frame.get("Place")
    if not subject:
        return "I see"
    subject = _subject(subject)
    be = "am" if subject == "I" else be_for(subject)
    if not what:
        return f"there {be} {subject}"
    return f"{subject} {be} {second_person(what)}"


def _subject(text: str) -> str:
    """The speaker's subject from the robot's side: "you" -> "I", "I" -> "you", "my keys" -> "your keys"."""
    low = text.strip().lower()
    if low == "you":
        return "I"
    if low in ("i", "me"):
        return "you"
    return second_person(text.strip())


# The first words of a question or a command. An utterance that starts otherwise and has no
# question mark tells the robot something: "there is a cup on the table", "I am thirsty".
_ASKING = _words(
    "is are was were am where what which who whose how why when do does did can could would will shall should "
    "may might must tell show say check see find look know guess let please go bring take give"
)
_VOCATIVE = re.compile(r"^(?:(?:robot|hey|hi|ok|okay|oh|so|well|listen|sorry|excuse me)\W*\s+)+")
_WH = re.compile(r"\b(?:where|what|which|whether|if|who)\b")


def _is_statement(frame: CommandFrame, text: str) -> bool:
    """Whether `frame` (Being_located, Being_in_category) was said as a statement, not asked."""
    if frame.frame not in ("Being_located", "Being_in_category"):
        return False
    said = " ".join(text.lower().split())
    if "?" in said:
        return False
    said = _VOCATIVE.sub("", said)
    words = re.findall(r"[a-z']+", said)
    if not words or re.sub(r"'(?:s|re|m)$", "", words[0]) in _ASKING:  # "what's there", "where're"
        return False
    subject = (frame.get("Theme") or frame.get("Item") or "").lower()
    before = said.split(subject, 1)[0] if subject and subject in said else said
    return not _WH.search(before)  # "I wonder where my keys are" asks


def _inside(part: str, whole: str) -> bool:
    return (
        bool(part.strip())
        and re.search(rf"(?<!\w){re.escape(part.strip().lower())}(?!\w)", whole.lower()) is not None
    )


_RELATIVE = frozenset(["that", "which", "who", "whom"])
_STATE_IS_PLACE = re.compile(
    r"^(?:is|are)\s+((?:in|on|at|inside|under|near|next to|behind|beside)\b.+)$", re.I
)


# object slots that stand for a thing said elsewhere in the utterance
_PRO_FORMS = frozenset(["one", "some", "any"])
_PERSONAL = frozenset(["it", "them"])


def pro_form_antecedents(text: str, frames: tuple[CommandFrame, ...]) -> tuple[CommandFrame, ...]:
    """`frames` with an object said as "one" / "some" / "any" standing for the thing named
    before it outside the frames: "i need a mug, could you bring me one" -> Theme "a mug"; "I
    need some coffee cups, bring me some" -> "some coffee cups"; "there are books on the shelf,
    take one" -> "one of the books". The thing is the last noun phrase before the pro-form that
    is not the object of a preposition ("I am in the kitchen, bring me one" names no thing).

    "it" / "them" is resolved the same way, places included ("go to the tv and switch it
    off"), only where no frame before it names an object: the executor takes it for that
    object otherwise (or for the one in hand, where nothing is named)."""
    if not any(
        el in _OBJECT_SLOTS and v.strip().lower() in _PRO_FORMS | _PERSONAL
        for f in frames
        for el, v in f.items
    ):
        return frames
    from .nlu.analysis import analyse_cached, semantic_head

    tokens = list(analyse_cached(text))
    phrases: list[tuple[int, int, int]] = []  # (start, end, head) of each noun chunk
    for i, tok in enumerate(tokens):
        if tok.chunk == "B":
            end = i + 1
            while end < len(tokens) and tokens[end].chunk == "I":
                end += 1
            head = semantic_head(tokens, i, end)
            if tokens[head].pos in ("NOUN", "PROPN") and tokens[head].lemma != "robot":  # not "robot, ..."
                phrases.append((i, end, head))
    out = list(frames)
    used: set[int] = set()
    for k in range(len(out)):
        for element, value in out[k].items:
            said = value.strip().lower()
            if element not in _OBJECT_SLOTS or said not in _PRO_FORMS | _PERSONAL:
                continue
            if said in _PERSONAL and any(
                el in _OBJECT_SLOTS and _filled(f, el) for f in out[:k] for el, _ in f.items
            ):
                continue  # "take the mug and put it on the sofa": the executor's
            at = next(
                (
                    t.i
                    for t in tokens
                    if t.lower == said and t.i not in used and t.dep != "det" and t.chunk != "I"
                ),
                None,
            )
            if at is None:
                continue
            used.add(at)
            before = [p for p in phrases if p[1] <= at and (said in _PERSONAL or tokens[p[2]].dep != "pobj")]
            if before:
                out[k] = out[k].with_elements(
                    [
                        (el, _antecedent(tokens, *before[-1], said) if el == element else v)
                        for el, v in out[k].items
                    ]
                )
    return tuple(out)


def _antecedent(tokens: list[Token], start: int, end: int, head: int, said: str) -> str:
    """What a pro-form `said` stands for, given the noun phrase tokens[start:end] it refers to:
    "one" of "some coffee cups" is "one of the coffee cups", of "a mug" "a mug"."""
    from .nlu.analysis import span_text

    phrase = span_text(tokens, start, end)
    if said in _PERSONAL:
        return phrase
    plural = tokens[head].tag in ("NNS", "NNPS")
    if tokens[start].dep == "poss":  # "my glasses": one of my glasses; "my cutlery"
        return f"one of {phrase}" if said == "one" and plural else phrase
    has_det = tokens[start].dep == "det"
    bare = span_text(tokens, start + 1, end) if has_det and end - start > 1 else phrase
    if said == "one":
        if plural:
            return f"one of the {bare}"
        return f"{'an' if bare[:1].lower() in 'aeiou' else 'a'} {bare}"
    return phrase if plural or has_det else f"some {bare}"


def _elided(frames: tuple[CommandFrame, ...]) -> tuple[CommandFrame, ...]:
    """ "bring the mug to the kitchen and then to the living room": the parser gives the second
    goal a Bringing of its own, without the Theme said once for both. A frame of the same kind
    as the one before it takes the required elements it lacks from that one, an object as "it"
    (the executor takes "it" for the object named before, wherever the steps before left it)."""
    out: list[CommandFrame] = []
    for frame in frames:
        prev = out[-1] if out else None
        if prev is not None and prev.frame == frame.frame and frame.mood == prev.mood:
            lacking = [
                el for el, _ in REQUIRED.get(frame.frame, ()) if not _filled(frame, el) and _filled(prev, el)
            ]
            if lacking:
                taken = [(el, "it" if el in _OBJECT_SLOTS else prev.get(el) or "") for el in lacking]
                frame = frame.with_elements([*taken, *frame.items])
        out.append(frame)
    return tuple(out)


def _fold(frames: tuple[CommandFrame, ...]) -> list[CommandFrame]:
    """Frames that are part of another frame's words, put where they belong:

    * "check if there's clothes in the washing machine", "check whether the tv is on the table":
      the Being_located is the question to check; the Inspecting around it goes;
    * "take the laptop that is on the table on the couch", "this is a bathroom where the door
      is on the right": the Being_located only says which laptop or what bathroom; it goes;
    * "check whether the mug is on the table" parsed with the place as the Inspecting's state:
      a Being_located question.
    """
    out = list(frames)
    located = [f for f in out if f.frame == "Being_located"]
    for check in [f for f in out if f.frame == "Inspecting"]:
        values = [v for _, v in check.items]
        for b in located:
            theme = b.get("Theme") or ""
            if any(_inside(theme, v) for v in values) or any(
                all(_inside(x, v) for _, x in b.items) for v in values
            ):
                out.remove(check)
                break
        else:
            m = _STATE_IS_PLACE.match((check.get("Desired_state") or "").strip())
            if m and check.get("Ground"):
                out[out.index(check)] = CommandFrame(
                    "Being_located",
                    {"Theme": check.get("Ground") or "", "Location": m.group(1)},
                    lexical_unit="be",
                )
    for b in [f for f in out if f.frame == "Being_located"]:
        k = out.index(b)
        theme = (b.get("Theme") or "").strip().lower()
        if theme in _RELATIVE and k > 0:  # "the laptop that is on the table": which laptop
            del out[k]
            continue
        values = [v for _, v in b.items]
        if values and any(
            g is not b and any(all(_inside(x, v) for x in values) for _, v in g.items) for g in out
        ):
            del out[k]  # "a bathroom where the door is on the right"
    return out
