"""The dialogue manager: from what the parser understood to what the robot says and does.

It confirms understood commands ("I will bring the coffee mug to you"), asks for a missing
required argument ("What should I bring?") and completes the command with the next answer,
and says when it did not understand. It knows nothing about robots or perception: the
console executes the frames it releases and reports back.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Literal

from .frames import CommandFrame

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
    ("Motion", "Goal"): ("Direction", "Distance"),  # "move forward 2 meters", "go back"
    ("Placing", "Goal"): ("Area",),  # "put it down"
}

# Verbs whose particle the lexical unit leaves out ("plug in the charger" -> LU "plug").
_PHRASAL = {"plug": "plug in", "pick": "pick up", "hook": "hook up"}
# "turn the radio" with no state said (on or off): say both rather than guess
_NO_STATE = {"switch": "switch on or off", "turn": "turn on or off"}

# Words that fill an object slot without naming anything: the slot still needs an answer.
_NOT_AN_OBJECT = {"me", "you", "us", "him", "her", "something", "anything", "stuff", "things", "one"}
_OBJECT_SLOTS = {"Theme", "Sought_entity", "Device", "Containing_object", "Ground"}

_PERSON_SWAP = {"me": "you", "my": "your", "mine": "yours", "i": "you", "myself": "yourself", "you": "me"}

TurnKind = Literal["execute", "ask", "not_understood", "social"]

# Greetings and thanks are not commands, but "Sorry, I did not understand" is the wrong answer.
_SOCIAL: tuple[tuple[re.Pattern[str], str], ...] = tuple(
    (re.compile(rf"^(?:(?:hey|ok|okay|oh)\W*\s*)?(?:{pattern})(?:\W+(?:robot|there|again|so much|a lot))*\W*$", re.I), reply)
    for pattern, reply in (
        (r"hello|hi|hey|hiya|good (?:morning|afternoon|evening)", "Hello! What can I do for you?"),
        (r"thanks?(?: you)?|thank you very much|cheers", "You are welcome."),
        (r"(?:good)?bye|see you(?: later)?|good night", "Goodbye!"),
        (r"how are you", "I am fine, thank you. What can I do for you?"),
        (r"what can you do|help", "I can go to places, find, bring, take and put down objects, follow people, "
         "turn, and tell you where things are. Try: bring me the coffee mug."),
    )
)  # fmt: skip

# "stop", "robot, stop it now!", "cancel that": said to a moving robot these must stop it,
# whatever the parser makes of them (it reads "stop" as Change_operational_state, "stop what?")
_STOP_RE = re.compile(
    r"^(?:(?:hey|ok|okay|robot|please|no)\W*\s*)*"
    r"(?:stop|halt|freeze|abort|cancel|wait|enough|hold on|stay|don'?t move)"
    r"(?:\s+(?:it|that|this|everything|moving|following(?: me| him| her| them)?|now|there|right now|the task|"
    r"please|robot))*\W*$",
    re.IGNORECASE,
)


def be_for(subject: str) -> str:
    """ "is" or "are" for a noun phrase: "the keys", "my glasses", "the mug and the cup" -> "are"."""
    words = subject.lower().split()
    if not words:
        return "is"
    if "and" in words or words[-1] in ("you", "we", "they", "them", "these", "those"):
        return "are"
    last = words[-1]
    return "are" if last.endswith("s") and not last.endswith(("ss", "us", "is")) and len(last) > 3 else "is"


def is_stop(text: str) -> bool:
    """Whether an utterance only tells the robot to stop what it is doing."""
    return bool(_STOP_RE.match(" ".join(text.split())))


def _second_person(text: str) -> str:
    """Turn the speaker's words around: "my keys" -> "your keys", "me" -> "you"."""
    return re.sub(
        r"\b(me|my|mine|i|myself|you)\b",
        lambda m: _PERSON_SWAP[m.group(0).lower()],
        text,
        flags=re.IGNORECASE,
    )


def describe(frame: CommandFrame) -> str:
    """What the robot will do, as a sentence fragment ("bring the coffee mug to you")."""
    e = {k: _second_person(v) for k, v in frame.items}
    theme = e.get("Theme", "it")
    name = frame.frame
    if name in ("Bringing", "Giving"):
        to = e.get("Beneficiary") or e.get("Recipient") or e.get("Goal")
        src = e.get("Source")
        text = f"bring {theme}"
        if src:
            text += f" from {_strip_prep(src)}"
        if to:
            text += f" to {_strip_prep(to)}"
        return text
    if name == "Taking":
        src = e.get("Source")
        return f"take {theme}" + (f" from {_strip_prep(src)}" if src else "")
    if name == "Placing":
        return f"put {theme} {_with_prep(e.get('Goal', 'down'), 'on')}"
    if name == "Releasing":
        return f"release {theme}"
    if name == "Motion" and not e.get("Goal") and (e.get("Direction") or e.get("Distance")):
        verb = frame.lexical_unit if frame.lexical_unit in ("come", "move", "go", "drive", "walk") else "move"
        return " ".join(x for x in (verb, e.get("Direction", "forward"), e.get("Distance", "")) if x)
    if name in ("Motion", "Arriving"):
        return f"go {_with_prep(e.get('Goal', 'there'), 'to')}"
    if name == "Locating":
        return f"look for {e.get('Sought_entity', 'it')}"
    if name == "Being_located":
        where = e.get("Location") or e.get("Place")
        be = be_for(theme)
        if where and theme.strip().lower() in ("what", "which", "anything", "something"):
            return f"tell you what is {where}"  # "what is on the table"
        # "is the mug in the kitchen" / "there is a cup on the table": check it in the map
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
            verb = "" if state.split()[0].lower() in ("is", "are") else "is "
            return f"check whether {ground} {verb}{state}"
        return f"inspect {ground}"
    if name == "Change_operational_state":
        state = e.get("Operational_state", "")
        device = e.get("Device", "it")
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
            return "remember that"
        return f"remember that {item} {'are' if item.lower() in ('you', 'we', 'they') else 'is'} {category}"
    # Attaching, Manipulation and anything else: the verb the user said and its elements
    said = [v for k, v in e.items() if k not in ("Agent", "Manner")]
    if frame.lexical_unit:
        return " ".join([_PHRASAL.get(frame.lexical_unit, frame.lexical_unit), *said])
    return f"carry out the {name.replace('_', ' ').lower()} command" + (f" on {said[0]}" if said else "")


_CLOSURE_VERBS = {"open", "close", "shut", "lock", "unlock", "lower", "raise", "seal"}


_PREPOSITIONS = ("to ", "into ", "onto ", "on ", "in ", "at ", "from ", "near ", "towards ", "inside ")


def _strip_prep(text: str) -> str:
    lower = text.lower()
    for prep in _PREPOSITIONS:
        if lower.startswith(prep):
            return text[len(prep) :]
    return text


def _with_prep(text: str, default: str) -> str:
    lower = text.lower()
    if any(lower.startswith(p) for p in _PREPOSITIONS) or lower in ("down", "there", "here", "back"):
        return text
    return f"{default} {text}"


@dataclass(frozen=True)
class DialogueTurn:
    """The manager's answer to one utterance: what to say, and the frames to execute now."""

    kind: TurnKind
    reply: str
    frames: tuple[CommandFrame, ...] = ()
    missing: tuple[str, ...] = ()


@dataclass
class DialogueManager:
    """Keeps the one open question of a conversation (a frame waiting for an argument)."""

    pending: CommandFrame | None = None
    pending_element: str | None = None
    history: list[tuple[str, str]] = field(default_factory=list)

    def respond(self, text: str, frames: tuple[CommandFrame, ...] | list[CommandFrame]) -> DialogueTurn:
        """Answer an utterance given the frames the parser found in it."""
        frames = tuple(frames)
        social = None if frames else next((r for pattern, r in _SOCIAL if pattern.match(text.strip())), None)
        if social is not None:  # "hello", "thank you": answered, and an open question stays open
            self.history.append((text, social))
            return DialogueTurn("social", social)
        if not frames and self.pending is not None and text.strip():
            frames = (self._fill_pending(text.strip()),)
        elif frames:
            self.pending = self.pending_element = None
        if not frames:
            turn = DialogueTurn("not_understood", "Sorry, I did not understand. Could you say it again?")
            self.history.append((text, turn.reply))
            return turn
        frames = tuple(_normalise(f, text) for f in frames)
        for frame in frames:
            missing = [(el, q) for el, q in REQUIRED.get(frame.frame, ()) if not _filled(frame, el)]
            if missing:
                self.pending, self.pending_element = frame, missing[0][0]
                question = missing[0][1]
                if frame.frame == "Closure" and frame.lexical_unit in _CLOSURE_VERBS:
                    question = f"What should I {frame.lexical_unit}?"  # not "open or close"
                turn = DialogueTurn("ask", question, missing=tuple(el for el, _ in missing))
                self.history.append((text, turn.reply))
                return turn
        self.pending = self.pending_element = None
        plan = " and then ".join(describe(f) for f in frames)
        turn = DialogueTurn("execute", f"I will {plan}.", frames=frames)
        self.history.append((text, turn.reply))
        return turn

    def _fill_pending(self, answer: str) -> CommandFrame:
        """The pending frame with the missing element set to the user's answer."""
        assert self.pending is not None and self.pending_element is not None
        elements = dict(self.pending.items)
        elements[self.pending_element] = re.sub(r"[.!?]+$", "", answer)
        return CommandFrame(self.pending.frame, elements, lexical_unit=self.pending.lexical_unit)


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
    """Two parses the replies and the executor would get wrong: "bring me" with "me" as the
    Theme (it is the Beneficiary), and a yes/no question "is the mug in the kitchen" with the
    place inside the Theme (it is the Location asked about)."""
    if frame.frame == "Being_located" and not frame.get("Location"):
        asked = re.sub(r"^(?:robot|please|\W)+", "", text.strip().lower())
        m = _WHERE_ASKED.match(frame.get("Theme") or "")
        if m and asked.split()[:1] in (["is"], ["are"]):
            elements = {k: v for k, v in frame.items if k != "Theme"}
            elements.update(Theme=m.group("theme"), Location=m.group("where"))
            return CommandFrame(frame.frame, elements, lexical_unit=frame.lexical_unit)
    theme = (frame.get("Theme") or "").strip().lower()
    if frame.frame in ("Bringing", "Giving") and theme in ("me", "us") and not frame.get("Beneficiary"):
        elements = {k: v for k, v in frame.items if k != "Theme"}
        elements["Beneficiary"] = frame.get("Theme") or theme
        return CommandFrame(frame.frame, elements, lexical_unit=frame.lexical_unit)
    return frame
