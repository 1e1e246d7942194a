"""The task executor: command frames -> a plan of robot steps, run one task at a time.

Every step goes through the runtime (and so the safety gate): navigation is ``GoTo`` to a
standing place from the floor plan, manipulation is ``PickUp`` / ``PutDown``, a lamp or a
light is switched with ``SwitchDevice`` at its switch, replies are ``Say``. An engaged emergency stop aborts the running task; a new command replaces it.

Where the robot knows the objects from its semantic map (``ConsoleWorldModel.objects_from``
"map"), a thing is fetched from where the map has it, and searched for where it is not there
(or where the map has none of its class yet): the map's other candidates first, then the
standing places, nearest first (``SEARCH_POLICY``), until the map sees one
(:meth:`TaskExecutor._search`).
"""

from __future__ import annotations

import logging
import math
import re
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

from dialogue.asr.domain import number_to_words
from dialogue.frames import CommandFrame
from dialogue.grounding import Entity, Grounding, after_relation, ground_element, ground_frame, phrase_head
from dialogue.manager import (
    asks_about_robot,
    asks_colour,
    asks_if_seen,
    be_for,
    describe,
    guides,
    progressive,
    second_person,
)
from perception.semantic_map.search import SearchPolicy
from robot_io.messages import Command, GoTo, PickUp, PutDown, Say, Stop, SwitchDevice
from robot_io.world import Place

from .runtime import ConsoleRuntime
from .world_model import COLOUR_TERMS, MAP_OBJECT, USER, ConsoleWorldModel, area_phrase

if TYPE_CHECKING:
    from perception.semantic_map import MapObject

log = logging.getLogger(__name__)

GOAL_TIMEOUT_S = 90.0
#: the longest move without a named goal ("move forward 20 meters" is refused, not driven)
MAX_MOVE_M = 5.0
#: how far "a little bit" is
SMALL_MOVE_M = 0.3
_UNITS_M = {"meter": 1.0, "metre": 1.0, "m": 1.0, "centimeter": 0.01, "centimetre": 0.01, "cm": 0.01,
            "foot": 0.3048, "feet": 0.3048, "step": 0.5}  # fmt: skip
#: Elements that name the object a command is about: a later "it" refers to the last of them.
OBJECT_ELEMENTS = ("Theme", "Sought_entity", "Entity", "Item", "Device", "Containing_object")
_ANAPHORS = {"it", "them", "this", "that", "one", "these", "those"}
_PERSONAL_PRONOUNS = frozenset(["it", "them"])
#: elements an "it" may stand in ("what colour is it": the Category)
_ANAPHOR_ELEMENTS = (*OBJECT_ELEMENTS, "Category")
#: object words that name nothing by themselves
_VAGUE = _ANAPHORS | {"some", "any", "one of them", "something", "anything"}
#: elements that name a place: a later "there" refers to the last of them
_PLACE_ELEMENTS = ("Goal", "Location", "Place", "Source", "Ground", "Area")
#: "ninety" -> 90, ... (spoken angles), longest phrases first
_NUMBER_WORDS = sorted(((number_to_words(n), n) for n in range(361)), key=lambda kv: -len(kv[0]))
TURNS_RAD = {"left": math.pi / 2, "right": -math.pi / 2, "around": math.pi, "back": math.pi}
#: Searching for a thing: where the robot looks from (perception.semantic_map.SearchPolicy),
#: how long it looks at each heading, and how probable the map must hold a sighting to go for it
SEARCH_POLICY = SearchPolicy()
SEARCH_LOOK_S = 1.2
SEARCH_MIN_PROBABILITY = 0.5
#: A thing the map saw longer ago than this is said to have been seen there then, not to be there
SEEN_LONG_AGO_S = 60.0


@dataclass(frozen=True)
class Search:
    """What a step searches for where it cannot be had as planned: a thing of the map's class
    `semantic_class`, not the one at `tried_m` (where the map had it, if it had it); picked up
    when found, or (not `pick`: "find the banana") gone to and said where it is."""

    semantic_class: str
    tried_m: tuple[float, float] | None = None
    pick: bool = True


@dataclass(frozen=True)
class Step:
    """One thing to do: ``command`` to send, then (for GoTo) wait for the goal."""

    description: str
    command: Command
    follow: str | None = None  # entity id of a tracked person to follow after ``command``
    handed: str | None = None  # what a hand-over holds out to the user ("the banana")
    # a PickUp of a thing the map has, searched for where it is not within reach; or the
    # announcement (a Say) that the robot will look for a thing the map has none of yet
    search: Search | None = None

    def to_dict(self) -> dict[str, str]:
        return {"step": self.description, "command": type(self.command).__name__}


@dataclass
class Plan:
    frame: CommandFrame
    steps: list[Step] = field(default_factory=list)
    answer: str | None = None  # what to say instead of (or after) acting
    problem: str | None = None  # why it cannot be done
    # the element `problem` asks the user to say again ("Which can do you mean: ...?"), if any,
    # and what a "yes" to it stands for ("Do you mean the water bottle?": "the water bottle")
    ask: str | None = None
    suggestion: str | None = None
    # the thing a kind said stood for ("something to drink": the water bottle, the one drink
    # known), or an "it" that a command before this one named; `frame` names it, and so does
    # the reply
    chosen: Entity | None = None
    # asks the map again when the answer is due: what is said after the steps before it
    recheck: Callable[[], str] | None = field(default=None, repr=False)
    # nothing needs doing ("switch on the lamp" when it is on): the answer is the reply, with
    # no "I will ..." before it
    nothing_to_do: bool = False

    def answer_from_map(self, question: Callable[[], str]) -> None:
        """Answer `question` now (the reply shows it) and again when it is said, after the
        steps before it: "put the mug on the table and tell me what is on the table"."""
        self.answer = question()
        self.recheck = question


class TaskExecutor:
    """Plans frames against the world model and runs the plan on its own thread."""

    def __init__(self, runtime: ConsoleRuntime, world: ConsoleWorldModel) -> None:
        self._runtime = runtime
        self._world = world
        self._lock = threading.Lock()
        self._cancel = threading.Event()
        # what the robot will be holding when the plan being made starts (plan_all sets it)
        self._will_hold: Entity | None = None
        # where the robot will stand, (x, y, yaw), when the plan being made starts
        self._will_be: tuple[float, float, float] | None = None
        # whether an earlier frame of the command being planned drives the robot somewhere
        self._driven = False
        # whether the frame planned last hands the user what the robot holds then
        self._handed_over = False
        # the furniture each object was on when a plan picked it up: where "put it back" puts it
        self._taken_from: dict[str, str] = {}
        # the last thing and place the commands so far named: "where is the banana" - "bring it
        # to me"; "go to the kitchen" - "what is there"
        self._last_thing: Grounding | None = None
        self._last_place: Grounding | None = None
        self._named_at_s = 0.0  # when a command last named them (time.monotonic)
        self._thread: threading.Thread | None = None
        self.current: str | None = None
        self.last_result: str | None = None
        self.task: list[str] = []  # what the running task does, a describe() fragment per frame

    # --- planning ------------------------------------------------------------------------

    def plan(self, frame: CommandFrame, groundings: list[Grounding]) -> Plan:
        """The steps for one frame; never raises for frames it cannot do (``problem`` says why)."""
        by_element = {g.element: g for g in groundings}
        name = frame.frame
        plan = Plan(frame)
        if name == "Motion" and not frame.get("Goal") and (frame.get("Direction") or frame.get("Distance")):
            self._move(plan, frame)
        elif name == "Motion" and not frame.get("Goal") and (frame.get("Path") or frame.get("Area")):
            plan.problem = f"I cannot {describe(frame)} yet"  # "move along the wall": no such motion here
        elif name in ("Motion", "Arriving"):
            self._go(plan, by_element.get("Goal"), "go to")
        elif name == "Change_direction":
            direction = (frame.get("Direction") or ("left" if frame.get("Angle") else "around")).lower()
            angle = next((a for word, a in TURNS_RAD.items() if word in direction), math.pi)
            degrees = _degrees(frame.get("Angle") or "")
            if degrees is not None:  # "turn right by 45 degrees"
                angle = math.copysign(math.radians(degrees), -1.0 if "right" in direction else 1.0)
            start = self._start_pose()
            if start is None:
                plan.problem = "I do not know where I am"
            else:  # from where the steps before it leave the robot ("go to the kitchen and turn left")
                x, y, yaw0 = start
                yaw = math.atan2(math.sin(yaw0 + angle), math.cos(yaw0 + angle))
                plan.steps.append(Step(f"turn {direction}", GoTo(x_m=x, y_m=y, yaw_rad=yaw)))
        elif (state := self._device_state(frame)) is not None:  # "is the lamp on"
            plan.answer, plan.nothing_to_do = state, True
        elif name == "Being_located" and frame.mood == "statement":
            plan.answer = self._check_statement(by_element)
        elif name == "Being_located" and _asks_what(frame.get("Theme")) and by_element.get("Location"):
            where = self._here(by_element["Location"])
            plan.answer_from_map(lambda: self._what_is_at(where))
        elif name == "Being_located" and (frame.get("Theme") or "").lower().startswith("how many "):
            counted, place = frame.get("Theme") or "", by_element.get("Location")
            plan.answer_from_map(lambda: self._how_many(counted, place))
        elif asks_about_robot(frame):
            plan.answer = self._where_am_i()  # "where are you"
        elif name == "Being_located" and (frame.get("Theme") or "").strip().lower() in (
            "who",
            "anybody",
            "anyone",
        ):
            plan.answer = self._who_is_here()  # "who is in the room"
        elif name in ("Locating", "Being_located"):
            element = "Sought_entity" if name == "Locating" else "Theme"
            grounding, conflict = self._resolve_colour(by_element.get(element))
            entity = _entity(grounding)
            unseen = self._unseen_class(grounding) if entity is None and name == "Locating" else None
            if unseen is not None:  # "find the banana", and the map has none yet: looked for
                plan.steps.append(
                    Step(
                        f"look for {_text(grounding)}",
                        Say(text=f"I have not seen {_indefinite(unseen)} yet. I will look for one."),
                        search=Search(unseen, pick=False),
                    )
                )
            elif entity is None:
                plan.problem = f"I do not know where {_text(grounding)} {be_for(_text(grounding))}"
            elif entity.id == USER.id:  # "where am i", with nobody seen who could be the speaker
                plan.answer = "I cannot see you, so I do not know where you are."
            elif conflict is not None:
                plan.problem = conflict
            else:
                asked = by_element.get("Location") or by_element.get("Place")
                yes_no = name == "Being_located"
                plan.answer_from_map(lambda: self._where_is(grounding, entity, asked if yes_no else None))
        elif name == "Being_in_category":
            item, category = _text(by_element.get("Item")), frame.get("Category")
            if frame.mood == "statement":
                pass  # "this is the kitchen", "I am thirsty": the confirmation acknowledged it
            elif category and category.strip().lower() in (*COLOUR_TERMS, "gray"):  # "is the banana yellow"
                plan.answer_from_map(lambda: self._has_colour(by_element.get("Item"), category))
            elif category:  # "is this the kitchen?": the room the robot is in, else it does not know
                plan.answer = self._is_this(item, by_element.get("Category"))
            else:
                plan.problem = "I did not understand what you asked"
        elif name == "Bringing" and guides(frame):  # "take me to the laundry room": lead the way
            goal = by_element.get("Goal")
            if self._go(plan, goal, "take you to") is not None:
                plan.answer = f"Here is {_text(goal, bare=True)}."
        elif name in ("Bringing", "Giving"):
            theme = by_element.get("Theme")
            target = by_element.get("Beneficiary") or by_element.get("Recipient") or by_element.get("Goal")
            said = _text(target, bare=True) if target is not None else ""
            if (
                target is not None
                and _entity(target) is None
                and target.text.strip().lower() in ("there", "over there")
            ):
                plan.problem = 'I do not know which place you mean by "there"'  # none named before it
            elif (
                target is not None and target.status == "unresolved" and said.lower() not in _ADVERBIAL_GOALS
            ):
                # "bring the banana to the bedroom" in a home without one: not back to the user
                plan.problem = f"I do not know where {said} {be_for(said)}"
            elif self._will_hold is not None and not self._holds(theme) and self._handed_over:
                # "bring me the mug and the banana": the mug, handed over, is put down by the user
                # (who asked for both at once), and then the banana is fetched
                plan.steps.append(Step(f"put the {self._will_hold.names()[0]} down here", PutDown(on=None)))
                theme = self._fetch(plan, theme, source=by_element.get("Source")) or theme
            elif self._will_hold is not None and not self._holds(theme):
                plan.problem = self._hand_full()
            elif not self._holds(theme):  # "take the mug and bring it to me": it is in hand already
                theme = self._fetch(plan, theme, source=by_element.get("Source")) or theme
            if plan.problem is None:
                self._deliver(plan, target, theme)
        elif name == "Taking":
            theme = by_element.get("Theme")
            if self._will_hold is not None and not self._holds(theme):
                plan.problem = self._hand_full()
            else:
                self._fetch(plan, theme, source=by_element.get("Source"))
        elif name == "Placing":
            theme, goal = by_element.get("Theme"), by_element.get("Goal")
            held = getattr(self._runtime.backend, "holding", None)
            held_names = () if held is None else (held.name.lower(), held.semantic_class.lower())
            goal_said = _text(goal, bare=True) if goal is not None else ""
            if (
                theme is not None
                and theme.status == "unresolved"
                and not theme.unknown_words  # "put the plate on the counter": "I cannot find the plate"
                and self._will_hold is None
            ):
                plan.problem = "I am not holding anything"  # "put it down" with nothing in hand
            elif (
                goal is not None and goal.status == "unresolved" and goal_said.lower() not in _ADVERBIAL_GOALS
            ):
                # "put the can in the bin" in a home without one: said before fetching anything
                plan.problem = f"I do not know where {goal_said} {be_for(goal_said)}"
            elif goal is not None and _entity(goal) is None and goal_said.lower() in ("there", "over there"):
                plan.problem = 'I do not know which place you mean by "there"'  # none named before it
            elif not self._holds(theme) and not any(n in _text(theme).lower() for n in held_names):
                self._fetch(plan, theme)
            if plan.problem is None and goal is None and (frame.get("Area") or "").strip().lower() == "back":
                self._put_back(plan, theme)  # "put it back": where it was taken from
            elif plan.problem is None and goal is None and frame.get("Area"):  # "put it down": here
                plan.steps.append(Step("put it down here", PutDown(on=None)))
            elif plan.problem is None:
                self._put(plan, goal)
        elif name == "Releasing":
            if self._will_hold is None:
                plan.problem = "I am not holding anything"
            else:
                plan.steps.append(Step(f"put the {self._will_hold.names()[0]} down", PutDown(on=None)))
        elif name == "Cotheme":
            person = _entity(by_element.get("Cotheme"))
            who = _text(by_element.get("Cotheme"))
            if person is None or not person.id.startswith("person:track:"):
                plan.problem = f"I cannot see {_text(by_element.get('Cotheme'), bare=True)}"
            else:
                plan.steps.append(Step(f"follow {who}", Say(text=f"I am following {who}."), follow=person.id))
        elif asks_if_seen(frame):  # "do you see the mug": answered from the map, where the robot is
            self._answer_if_seen(plan, by_element.get("Ground"))
        elif name == "Inspecting" and not frame.get("Desired_state"):
            # "check the kitchen": go there and say what the map has there
            ground = by_element.get("Ground")
            thing = _entity(ground)
            if (thing is not None and thing.id.startswith("object:")) or len(_tied_objects(ground)) > 1:
                # "check the box behind the tv": the thing (asked which, or where the words put
                # it), gone to, and where the map has it
                found = self._find(plan, ground, carry=False)
                if found is not None and self._go(plan, found[1], "go to") is not None:
                    seen, checked = found
                    plan.answer_from_map(lambda: self._where_is(checked, seen, None))
            elif self._go(plan, ground, "go to") is not None and ground is not None:
                plan.answer_from_map(lambda: self._what_is_at(ground))
        elif name == "Perception_active" and by_element.get("Phenomenon") is None:
            # "look around": what the map has where the robot is
            here = self._here(Grounding("Location", "here", "unresolved"))
            plan.answer_from_map(lambda: self._what_is_at(here))
        elif name == "Perception_active":
            self._face(plan, by_element.get("Phenomenon"))
        elif name == "Change_operational_state" and by_element.get("Device") is not None:
            self._switch(plan, frame, by_element["Device"])
        else:  # doors and the like: the simulated home has none to act on or see
            plan.problem = f"I cannot {describe(frame)} yet"
        return plan

    def _switch(self, plan: Plan, frame: CommandFrame, device: Grounding) -> None:
        """ "switch on the lamp": go to its switch and switch it (already on: said so); "the
        light" with two lights: asked which, "all the lights" / "the lights": each in turn; a
        thing that is no device: the devices it can."""
        devices = [e for e in self._world.entities() if e.id.startswith("device:")]
        tied = (
            [e for e, _ in device.candidates if e.id.startswith("device:")] if device.entity is None else []
        )
        last = device.text.split()[-1].lower() if device.text.split() else ""
        every = re.search(r"\b(?:all|both|every)\b", device.text, re.I) is not None or (
            last.endswith("s") and phrase_head(device.text) == last[:-1]  # a plural: "the lights"
        )
        if len(tied) > 1 and not every:
            plan.problem = f"Which {_head_noun(device.text)} do you mean: {_either(tied)}?"
            plan.ask = device.element
            return
        head = phrase_head(device.text)
        if every:  # every device the head noun names, however the phrase was grounded
            tied = [
                e
                for e in devices
                if e.type == head or any(phrase_head(r) == head for r in e.lexical_references)
            ]
        entity = _entity(device) if len(tied) < 2 else tied[0]
        if entity is None or not entity.id.startswith("device:"):
            can = (
                f"; I can switch {_either_words([_name_of(e) for e in devices], 'and')}"
                if devices
                else " yet"
            )
            plan.problem = f"I cannot {describe(frame)}{can}"
            return
        targets = tied if len(tied) > 1 else [entity]
        names = _either_words([_name_of(e) for e in targets], "and")
        said = (frame.get("Operational_state") or "").lower().split()
        wanted = {"on": True, "off": False}.get(said[-1] if said else "")
        if wanted is None:
            plan.problem = f"I do not know whether to switch {names} on or off"
            return
        state, be = ("on" if wanted else "off"), ("are" if len(targets) > 1 else "is")
        todo = [e for e in targets if self._world.device_on(e) is not wanted]
        if not todo and not plan.steps:
            plan.answer, plan.nothing_to_do = f"{_capital(names)} {be} already {state}.", True
            return
        for each in todo:
            named = replace(device, text=_name_of(each), entity=each, status="grounded", unknown_words=())
            if self._go(plan, named, "go to") is None:
                return
            name = each.id.removeprefix("device:")
            plan.steps.append(Step(f"switch {state} the {name}", SwitchDevice(device=name, on=wanted)))
        plan.answer = f"{_capital(names)} {be} {state} now."

    def _device_state(self, frame: CommandFrame) -> str | None:
        """ "is the lamp on", "check if the lamp is on", "are the lights off": the answer from
        the devices' states; None where the frame asks no such thing (or of no device)."""
        if frame.frame == "Being_located" and frame.mood != "statement":
            words = (frame.get("Theme") or "").split()
            said, state = " ".join(words[:-1]), (words[-1].lower() if words else "")
        elif frame.frame == "Inspecting":
            said = frame.get("Ground") or ""
            state = ((frame.get("Desired_state") or "").lower().split() or [""])[-1]
        else:
            return None
        if state not in ("on", "off") or not said.strip():
            return None
        devices = [e for e in self._world.entities() if e.id.startswith("device:")]
        grounding = ground_element("Device", said, devices)
        named = [grounding.entity] if grounding.entity is not None else [e for e, _ in grounding.candidates]
        states = [(e, self._world.device_on(e)) for e in named]
        if not states or any(on is None for _, on in states):
            return None
        wanted = state == "on"
        parts = [f"{_name_of(e)} is {'on' if on else 'off'}" for e, on in states]
        yes = "Yes, " if all(on is wanted for _, on in states) else ""
        yes = "No, " if all(on is not wanted for _, on in states) else yes
        return _capital(yes + _either_words(parts, "and")) + "."

    def _move(self, plan: Plan, frame: CommandFrame) -> None:
        """A move without a goal: "move forward 2 meters", "go back", "come back" (to the
        user), "go left" (turn, then 1 m unless a distance is said)."""
        direction = (frame.get("Direction") or "forward").lower()
        start = self._start_pose()
        if start is None:
            plan.problem = "I do not know where I am"
            return
        user = self._world.user_place
        if "back" in direction and frame.lexical_unit in ("come", "return") and user is not None:
            plan.steps.append(
                Step("come back to you", GoTo(x_m=user.x_m, y_m=user.y_m, yaw_rad=user.yaw_rad))
            )
            return
        metres = _metres(frame.get("Distance") or "")
        if metres is None:
            metres = 1.0
        if metres > MAX_MOVE_M:
            plan.problem = f"I only move up to {MAX_MOVE_M:g} metres without a place to go to"
            return
        x, y, yaw = start
        sign = -1.0 if any(w in direction for w in ("back", "backward")) else 1.0
        if "left" in direction or "right" in direction:
            yaw += math.pi / 2 if "left" in direction else -math.pi / 2
            yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        tx, ty = x + sign * metres * math.cos(yaw), y + sign * metres * math.sin(yaw)
        plan.steps.append(Step(f"move {direction} {metres:g} m", GoTo(x_m=tx, y_m=ty, yaw_rad=yaw)))

    def _face(self, plan: Plan, target: Grounding | None) -> None:
        """ "look at the dining table": turn on the spot towards it."""
        entity = _entity(target)
        start = self._start_pose()
        if entity is not None and entity.id == USER.id:  # the user stands where the command was given
            plan.answer = "I am looking at you."
            return
        if entity is not None:  # look at the table, not where one stands
            entity = self._as_furniture(entity)
        if entity is None or entity.position_m is None:
            what = _text(target, bare=True)
            plan.problem = f"I do not know where {what} {be_for(what)}"
            return
        if start is None:
            plan.problem = "I do not know where I am"
            return
        x, y, _ = start
        yaw = math.atan2(entity.position_m[1] - y, entity.position_m[0] - x)
        plan.steps.append(Step(f"look at {_text(target, bare=True)}", GoTo(x_m=x, y_m=y, yaw_rad=yaw)))

    def _where_am_i(self) -> str:
        """ "where are you": the robot's area and the furniture it stands by."""
        odom = self._runtime.backend.latest_odometry
        if odom is None:
            return "I do not know where I am."
        loc = self._world.locate(Entity("robot", "robot", (), (odom.pose.x_m, odom.pose.y_m, 0.0)))
        if loc.area is None:
            return "I am somewhere I cannot name."
        return f"I am in {area_phrase(loc.area)}" + (f", near the {loc.near}." if loc.near else ".")

    #: how long the thing and place a command named stay what a later "it" / "there" means: a
    #: conversation's reach, not the console's life ("bring it to me" an hour on names nothing)
    MEMORY_S = 300.0

    def forget(self) -> None:
        """Forget the thing and place the commands so far named (a later "it" names nothing)."""
        self._last_thing = self._last_place = None

    def inventory(self, kind: str) -> str:
        """What the map holds, listed: "areas" ("I know 3 rooms: ..."), "furniture", "places"
        (both), "things" ("My map has 9 things: ..."), "bring" (the things, as what can be brought)."""
        prefixes = {"areas": ("area:",), "furniture": ("furniture:",), "places": ("area:", "furniture:")}
        entities = self._world.entities()
        known = [e for e in entities if e.id.startswith(prefixes.get(kind, ("object:",)))]
        if kind == "places":  # and the places to go to that are neither ("the door")
            named = {n for e in known for n in e.names()}
            known += [e for e in entities if e.id.startswith("place:") and not set(e.names()) & named]
        n = len(known)
        listed = _either(known).replace(" or ", " and ") if known else ""
        if kind in ("areas", "furniture", "places"):
            one, many = {"areas": ("room", "rooms"), "furniture": ("piece of furniture", "pieces of furniture"),
                         "places": ("place", "places")}[kind]  # fmt: skip
            if not n:
                return f"I do not know any {many} yet."
            return f"I know {number_to_words(n)} {one if n == 1 else many}: {listed}."
        if not n:
            return "My map has no things in it yet."
        things = f"{number_to_words(n)} {'thing' if n == 1 else 'things'}"
        if kind == "bring":
            return f"I can bring you any of the {things} my map has: {listed}."
        return f"My map has {things}: {listed}."

    def _robot_area(self) -> str | None:
        """The area the robot stands in now, if the floor plan names one."""
        odom = self._runtime.backend.latest_odometry
        return None if odom is None else self._area_at((odom.pose.x_m, odom.pose.y_m, odom.pose.yaw_rad))

    def _area_at(self, pose: tuple[float, float, float] | None) -> str | None:
        """The area at (x, y, yaw) `pose`, if the floor plan names one."""
        floor = self._world.floor_plan
        return None if pose is None or floor is None else floor.area_at(pose[0], pose[1])

    def _here(self, where: Grounding) -> Grounding:
        """ "here" as a place unknown to the map: the area the robot is in (or will be in, after
        the steps planned before it); any other grounding as it is."""
        if where.entity is not None or where.text.strip().lower() not in ("here", "in here"):
            return where
        area = self._area_at(self._start_pose())
        entity = next((e for e in self._world.entities() if e.id == f"area:{area}"), None)
        if area is None or entity is None:
            return where
        return replace(where, text=area_phrase(area), status="grounded", entity=entity, confidence=1.0)

    def _is_this(self, item: str, category: Grounding | None) -> str:
        """ "is this the kitchen?": yes or no from the area the robot stands in; "what colour
        is the mug": the colour the backend gives the thing."""
        asked, said = _entity(category), _text(category)
        if asks_colour(item):
            return self._has_colour(category, None)
        thing = None if asked is None else self._as_furniture(asked)
        if item.strip().lower() == "what":  # "what is the mug": what kind of thing, and where
            if thing is not None and self._is_area(thing):  # "what is the kitchen"
                name = thing.id.partition(":")[2]
                return f"{_capital(area_phrase(name))} is {'a room' if name.endswith('room') else 'an area'} of this home."
            if thing is None or not thing.id.startswith(("object:", "furniture:")):
                return f"I do not know what {said} {be_for(said)}."
            kind = thing.type.replace("_", " ")
            return f"The {thing.names()[0]} is {_indefinite(kind)}, {self._world.describe_location(thing)}."
        here = self._robot_area()
        if item.lower() in ("this", "here", "this room", "it") and asked is not None and self._is_area(asked):
            if here is None:
                return "I do not know which room I am in."
            if asked.id.endswith(f":{here}"):
                return f"Yes, this is the {here}."
            return f"No, I think this is {area_phrase(here)}."
        return f"I do not know whether {item} {be_for(item)} {second_person(said)}."

    def _answer_if_seen(self, plan: Plan, asked: Grounding | None) -> None:
        """ "do you see the mug": where the map has it (the map, not a claim of sight); "can you
        see the kitchen": whether the robot is in it."""
        known = _entity(asked)
        if known is None:
            plan.problem = f"I do not know where {_text(asked)} {be_for(_text(asked))}"
        elif self._is_area(known):
            plan.answer_from_map(lambda: self._in_area(known))
        else:
            plan.answer_from_map(lambda: f"My map has {_text(asked)} {self._world.describe_location(known)}.")

    def _in_area(self, area: Entity) -> str:
        """Whether the robot is in `area` (a room or its place): "Yes, I am in the kitchen area"."""
        here, name = self._robot_area(), area.id.partition(":")[2]
        if here is None:
            return "I do not know which room I am in."
        return f"Yes, I am in {area_phrase(here)}." if here == name else f"No, I am in {area_phrase(here)}."

    def _has_colour(self, item: Grounding | None, asked: str | None) -> str:
        """ "what colour is the mug" (`asked` None): the colour the backend gives the thing; "is
        the banana yellow": yes or no before it."""
        thing, said = _entity(item), _text(item)
        colour = self._world.colour_of(thing) if thing is not None else None
        if thing is None or colour is None:
            return f"I do not know what colour {said} {be_for(said)}."
        if asked is None:
            return f"The {thing.names()[0]} is {colour}."
        wanted = "grey" if asked.strip().lower() == "gray" else asked.strip().lower()
        return f"{'Yes' if colour == wanted else 'No'}, the {thing.names()[0]} is {colour}."

    def _who_is_here(self) -> str:
        """ "who is in the room": the people tracked now, by name once recognised."""
        people = [e for e in self._world.entities() if e.id.startswith("person:track:")]
        if not people:
            return "I cannot see anybody."
        named = [e.lexical_references[0] for e in people if e.lexical_references]
        unknown = len(people) - len(named)
        parts = named + (
            [f"{unknown} {'person' if unknown == 1 else 'people'} I do not know"] if unknown else []
        )
        listed = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
        return f"I can see {listed}."

    def _check_statement(self, by_element: dict[str, Grounding]) -> str | None:
        """What the robot adds when told where something is ("the mug is in the kitchen"):
        nothing when its map agrees or knows nothing of it, else where its map has it."""
        theme, where = by_element.get("Theme"), by_element.get("Location") or by_element.get("Place")
        entity, place = _entity(theme), _entity(where)
        if theme is not None and theme.text.strip().lower() == "you":  # "you are in the bedroom"
            area = self._robot_area()
            said = _RELATION.sub("", _text(where, bare=True)) if where is not None else ""
            if area is not None and place is None and where is not None and _unknown_words(where):
                # "you are in a very big bathroom" in a home without one: not acknowledged as so
                room = phrase_head(said) or _bare_noun_phrase(said)
                return f"My map has no {room}: I think I am in {area_phrase(area)}."
            if area is None or place is None or not self._is_area(place) or place.id.endswith(f":{area}"):
                return None
            return f"I think I am in {area_phrase(area)}."
        if entity is None or not entity.id.startswith("object:") or self._is_at(entity, place) is not False:
            return None  # furniture ("there are six chairs") is not moved about
        return f"My map has {_text(theme)} {self._world.describe_location(entity)}."

    def _surface_in(self, area: Entity) -> Entity | None:
        """The furniture to put things on in `area` (a room, or its place; None for anything else):
        of a class things are put on (:data:`SURFACE_CLASSES`), with a place to stand at, the one
        whose place is nearest the area's own; None when the area has none."""
        plan = self._world.floor_plan
        if plan is None or not self._is_area(area):
            return None
        name = area.id.partition(":")[2]
        centre = plan.place(name)
        found = []
        for e in self._world.entities():
            stand = plan.place(e.id.removeprefix("furniture:")) if e.id.startswith("furniture:") else None
            if stand is None or e.type not in SURFACE_CLASSES or plan.area_at(stand.x_m, stand.y_m) != name:
                continue
            far = 0.0 if centre is None else math.hypot(stand.x_m - centre.x_m, stand.y_m - centre.y_m)
            found.append((far, e.id, e))
        return min(found)[2] if found else None

    def _as_furniture(self, entity: Entity) -> Entity:
        """The piece of furniture a standing place is named after ("place:couch" -> the couch), else `entity`."""
        if not entity.id.startswith("place:"):
            return entity
        name = entity.id.removeprefix("place:")
        return next((e for e in self._world.entities() if e.id == f"furniture:{name}"), entity)

    def _start_pose(self) -> tuple[float, float, float] | None:
        """(x, y, yaw) where the steps planned so far leave the robot, else where it is now."""
        if self._will_be is not None:
            return self._will_be
        odom = self._runtime.backend.latest_odometry
        return None if odom is None else (odom.pose.x_m, odom.pose.y_m, odom.pose.yaw_rad)

    def _what_is_at(self, where: Grounding) -> str:
        """ "what is on the dining table": the objects the map has there ("what is on the table"
        with two tables: on each)."""
        place = _entity(where)
        bare = _text(where, bare=True)
        if place is None and bare.lower() == "there":  # "what is in there" with no place named before
            return 'I do not know which place you mean by "there".'
        if place is None:
            return f"I do not know where {bare} {be_for(bare)}."
        tied = self._tied_places(where)
        answers, empty = [], []
        near = re.match(r"(?:near|next to|close to|beside|by)\s", _text(where), re.IGNORECASE) is not None
        for each in tied or [place]:
            things = [
                e
                for e in self._world.entities()
                if e.id.startswith("object:") and (self._is_near(e, each) if near else self._is_at(e, each))
            ]
            if not things:
                empty.append(each)
                continue
            phrase = self._at_phrase(replace(where, text=_name_of(each)) if tied else where, each)
            names = [f"the {e.names()[0]}" for e in things]
            listed = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
            answers.append(f"{_capital(phrase)} there {'is' if len(names) == 1 else 'are'} {listed}.")
        if empty:  # "what is on the chair": "I know of nothing on chair 1, chair 2, chair 3 or chair 4."
            said = replace(where, text=_either(empty)) if tied else where
            answers.append(f"I know of nothing {self._at_phrase(said, empty[0])}.")
        return " ".join(answers)

    def _tied_places(self, grounding: Grounding | None) -> list[Entity]:
        """The different places an ambiguous place phrase names equally well ("the table": the
        dining table and the coffee table), each as its furniture where it is a piece of it (a
        piece and its standing place are one place); [] unless there are two or more."""
        if grounding is None or grounding.entity is not None or grounding.status != "ambiguous":
            return []
        found: dict[str, Entity] = {}
        for entity, _ in grounding.candidates:
            if ":" not in entity.id or entity.id.startswith(("object:", "person:")):
                continue  # things are asked about by _tied_objects
            entity = self._as_furniture(entity)
            if entity.id.startswith("place:") and self._is_area(entity):  # the kitchen's place is the kitchen
                entity = replace(entity, id=f"area:{entity.id.removeprefix('place:')}")
            found.setdefault(entity.id, entity)
        return list(found.values()) if len(found) > 1 else []

    def _where_is(self, said: Grounding | None, entity: Entity, asked: Grounding | None) -> str:
        """ "where is the mug": where the map has it; "is the mug in the kitchen?" (`asked`) gets
        a yes or a no before that."""
        subject = _text(said)
        area = self._area_named(entity)
        if area is not None and asked is None:  # "where is the kitchen": what is there, and the robot
            return self._where_area(area)
        if _unknown_words(said):  # "where is the bottle of wine": not the water bottle as if it were one
            nearest = f"the {entity.names()[0]} is {self._world.describe_location(entity)}"
            return f"I know of no {_bare_noun_phrase(_LOCATIVE.split(subject)[0])}. {_capital(nearest)}."
        tied = _tied_objects(said)
        likelier = self._likelier(tied)  # the map's best candidate of the class
        things = [likelier] if likelier is not None else tied if len(tied) > 1 else [entity]
        entity = things[0] if likelier is not None else entity
        verdicts = set() if asked is None else {self._is_at(e, _entity(asked)) for e in things}
        verdict = None if None in verdicts or not verdicts else True in verdicts
        wheres = {self._world.describe_location(e) for e in things}
        if len(wheres) > 1:
            # "where is the coffee": the coffee mug and the coffee can, each where it is
            parts = [f"the {e.names()[0]} is {self._world.describe_location(e)}" for e in things]
            where = _capital("; ".join(parts)) + "."
        else:
            if len(things) > 1:  # "is there a can in the kitchen": both are, on the kitchen counter
                subject = _either(things).replace(" or ", " and ")
            elif (said is not None and said.category is not None) or re.match(
                r"(?:a|an|any|some)\s", subject, re.IGNORECASE
            ):
                # "is there a mug in the kitchen": "No. The coffee mug is ...", not "A mug is ..."
                subject = f"the {entity.names()[0]}"
            be = "are" if len(things) > 1 else be_for(subject)
            where = f"{_capital(subject)} {be} {self._world.describe_location(entity)}."
            ago = self._world.seen_ago_s(entity) if len(things) == 1 else None
            if ago is not None and ago >= SEEN_LONG_AGO_S:  # the map's, and not of the last minute
                where = f"I last saw {subject} {self._world.describe_location(entity)}, {_ago(ago)}."
        return where if verdict is None else ("Yes. " if verdict else "No. ") + where

    def _area_named(self, entity: Entity) -> str | None:
        """The area an entity is (an area, or the place to stand in one), else None."""
        floor = self._world.floor_plan
        name = entity.id.partition(":")[2]
        if entity.id.startswith("area:") or (
            entity.id.startswith("place:") and floor is not None and any(a.name == name for a in floor.areas)
        ):
            return name
        return None

    def _where_area(self, area: str) -> str:
        """ "The kitchen area is where the kitchen counter, the sink and the coffee machine are.
        I am in the living room." """
        furniture = [
            e
            for e in self._world.entities()
            if e.id.startswith("furniture:") and self._world.locate(e).area == area
        ]
        name = _capital(area_phrase(area))
        if furniture:
            be = "are" if len(furniture) > 1 else "is"
            where = f"{name} is where {_either(furniture).replace(' or ', ' and ')} {be}."
        else:
            where = f"{name} is one of the rooms I know."
        here = self._robot_area()
        if here == area:
            return f"{where} I am there now."
        return f"{where} I am in {area_phrase(here)}." if here else where

    def _at_phrase(self, where: Grounding, place: Entity) -> str:
        """Where, said as a place things are at: "in the kitchen", "on the dining table" (also
        for "to the kitchen", "the kitchen", "there in the kitchen")."""
        phrase = re.sub(r"^(?:there\s+)?(?:(?:to|into|towards?)\s+)?", "", _text(where), flags=re.IGNORECASE)
        if phrase.split()[0].lower() not in _PLACE_PREPOSITIONS:  # "near the table" stays as it is
            phrase = ("in " if self._is_area(place) else "on ") + phrase
        return phrase

    def _how_many(self, asked: str, where: Grounding | None) -> str:
        """ "how many chairs are there (in the dining area)": a count of the map's things of
        that name or head noun ("chair 1", "chair 2" are chairs; "the coffee can" is a can),
        where a place is said, there."""
        noun = re.sub(r"^how many\s+", "", asked.strip(), flags=re.IGNORECASE).lower()
        kind = noun[:-1] if noun.endswith("s") and not noun.endswith("ss") else noun
        if where is not None and where.text.strip().lower() in ("there", "here", "in here"):
            where = None if where.text.strip().lower() == "there" else self._here(where)
        place = _entity(where)
        if where is not None and place is None:
            return f"I do not know where {_text(where, bare=True)} {be_for(_text(where, bare=True))}."
        things = [
            e for e in self._world.entities()
            if e.id.startswith(("object:", "furniture:"))
            and ((kind in ("object", "thing") and e.id.startswith("object:"))
                 or any(kind in _heads(n) for n in (*e.names(), e.type)))
            and (place is None or self._is_at(e, place))
        ]  # fmt: skip
        phrase = "" if where is None or place is None else " " + self._at_phrase(where, place)
        count = "no" if not things else str(len(things))
        return f"My map has {count} {noun if len(things) != 1 else kind}{phrase}."

    def _is_at(self, entity: Entity, place: Entity | None) -> bool | None:
        """Whether `entity` is in/on `place` (an area, a piece of furniture, or the standing
        place of either); None when `place` is not a known place."""
        if place is None or ":" not in place.id:
            return None
        kind, name = place.id.split(":", 1)
        loc = self._world.locate(entity)
        if self._is_area(place):
            return loc.area == name
        if kind in ("furniture", "place"):
            return loc.near == name
        return None

    def _is_near(self, entity: Entity, place: Entity) -> bool | None:
        """Whether `entity` is on or within 1 m of the footprint of a piece of furniture (or its
        standing place): "what is near the couch"; in/on `place` for anything else."""
        plan, furniture = self._world.floor_plan, self._as_furniture(place)
        box = None
        if plan is not None and furniture.id.startswith("furniture:"):
            box = next((b for b in plan.furniture if f"furniture:{b.name}" == furniture.id), None)
        if box is None or entity.position_m is None:
            return self._is_at(entity, place)
        return box.footprint_contains(entity.position_m[0], entity.position_m[1], 1.0)

    def _is_area(self, place: Entity) -> bool:
        """Whether a place entity is a room or area (or its standing place), not furniture."""
        kind, _, name = place.id.partition(":")
        plan = self._world.floor_plan
        return kind == "area" or (
            kind == "place" and plan is not None and name in {a.name for a in plan.areas}
        )

    def _hand_full(self) -> str:
        assert self._will_hold is not None
        return f"I can carry one thing at a time, and I will be holding the {self._will_hold.names()[0]}"

    def _holds(self, grounding: Grounding | None) -> bool:
        """Whether the robot will hold this object when the plan starts."""
        entity = _entity(grounding)
        return entity is not None and self._will_hold is not None and entity.id == self._will_hold.id

    def _go(self, plan: Plan, grounding: Grounding | None, verb: str) -> Place | None:
        entity = _entity(grounding)
        if (
            entity is None
            and grounding is not None
            and grounding.text.strip().lower() in ("here", "over here")
        ):
            entity = USER  # "come here": where the command was given
        tied = self._tied_places(grounding)
        stands = {None if (at := self._world.locate(e).place) is None else at.name for e in tied}
        unknown = _unknown_words(grounding)
        said = _RELATION.sub("", _text(grounding, bare=True))  # "to the laundry room" -> "the laundry room"
        none_such = f"I know of no {_bare_noun_phrase(said)}. " if unknown else ""
        if len(stands) > 1 and grounding is not None:  # "go to the table" with two tables: ask
            plan.problem = f"{none_such}Which {_head_noun(grounding.text)} do you mean: {_either(tied)}?"
            plan.ask = grounding.element
            return None
        if unknown and entity is not None and grounding is not None:
            # "go to the dinner table": not the dining table unasked
            plan.suggestion = _name_of(self._as_furniture(entity))
            plan.problem = f"{none_such}Do you mean {plan.suggestion}?"
            plan.ask = grounding.element
            return None
        if entity is None:
            what = _text(grounding, bare=True)
            if what.lower() in ("there", "it", "that"):  # "go there" with no place named before
                plan.problem = f'I do not know which place you mean by "{what}"'
            else:
                plan.problem = f"I do not know where {what} {be_for(what)}"
            return None
        place = self._world.locate(entity).place
        if place is None:
            plan.problem = f"I do not know how to reach {_text(grounding)}"
            return None
        start = _after(self._will_be, plan.steps)  # with this frame's own steps so far
        driven = self._driven or any(isinstance(st.command, GoTo) for st in plan.steps)
        if driven and start is not None and _same_pose(start, place):
            return place  # "go to the dining table and pick up the mug": there already
        plan.steps.append(
            Step(f"{verb} {place.name}", GoTo(x_m=place.x_m, y_m=place.y_m, yaw_rad=place.yaw_rad))
        )
        return place

    def _in_area_said(self, grounding: Grounding, entities: Sequence[Entity]) -> Grounding:
        """A grounding whose own words name a room its entity is not in, chosen again among the
        things of its head noun in that room: "the living room table" is the coffee table (the
        dining table is "the table" by name, in the dining area); where the room holds none, its
        words are unknown ones ("the kitchen mug": "I know of no kitchen mug. Do you mean ...?");
        where it holds several, they are tied. A grounding without a room of its own as it is."""
        chosen, plan = _entity(grounding), self._world.floor_plan
        head = phrase_head(grounding.text)
        if chosen is None or plan is None or head is None or chosen.id.startswith(("area:", "person:")):
            return grounding
        said = after_relation(_RELATION.sub("", grounding.text.strip().lower()))
        before_head = re.findall(r"[a-z]+", _WHAT_ENDS.split(said)[0])
        before_head = before_head[: before_head.index(head)] if head in before_head else []
        own = _name_words(chosen)
        area = next(
            (
                a.name
                for a in plan.areas
                if set(words := re.findall(r"[a-z]+", a.name)) <= set(before_head) and not set(words) <= own
            ),
            None,
        )
        if area is None:
            return grounding
        alike = {  # the things, furniture and places of the head noun, a piece and its place as one
            (e := self._as_furniture(c)).id: e
            for c in entities
            if c.id.startswith(("object:", "furniture:", "place:"))
            and any(head in _heads(n) for n in (*c.names(), c.type))
        }
        there = [e for e in alike.values() if self._world.locate(e).area == area and not self._is_area(e)]
        if len(there) == 1:
            return replace(grounding, status="grounded", entity=there[0], candidates=((there[0], 1.0),))
        if not there:  # "the kitchen mug": no mug in the kitchen
            room_words = tuple(re.findall(r"[a-z]+", area))
            return replace(grounding, unknown_words=(*grounding.unknown_words, *room_words))
        return replace(grounding, status="ambiguous", entity=None, candidates=tuple((e, 1.0) for e in there))

    def _theme_at_source(self, groundings: list[Grounding], entities: Sequence[Entity]) -> list[Grounding]:
        """ "bring me the bottle from the dining table", "take the book on the shelf": the Theme is
        a thing at the Source (or at the places its own words name), where the map has one of that
        name there (the best match overall may be elsewhere)."""
        theme = next((g for g in groundings if g.element == "Theme"), None)
        thing = _entity(theme)
        if theme is None or thing is None or not thing.id.startswith("object:"):
            return groundings
        wheres = [self._places_named(w) for w in self._wheres(theme, groundings, entities)]
        wheres = [places for places in wheres if places]
        if not wheres or all(any(self._on_or_in(thing, p) is not False for p in places) for places in wheres):
            return groundings
        there = [
            e
            for e in entities
            if e.id.startswith("object:")
            and all(any(self._on_or_in(e, p) for p in places) for places in wheres)
        ]
        other = ground_element("Theme", theme.text, there) if there else None
        if other is None or (other.entity is None and not other.candidates):
            return groundings  # none there: _fetch says so
        said = set(re.findall(r"[a-z]+", _WHAT_ENDS.split(theme.text.lower())[0]))
        shared = said & _name_words(thing)
        if not all(shared <= _name_words(e) for e in [_entity(other)] if e is not None):
            return groundings  # "the bottle of water on the table": not the mustard bottle there
        return [replace(other, unknown_words=theme.unknown_words) if g is theme else g for g in groundings]

    def _wheres(
        self, theme: Grounding | None, groundings: Sequence[Grounding], entities: Sequence[Entity]
    ) -> list[Grounding]:
        """Where the thing to fetch is said to be: the Source, else the places the Theme's own
        words put it ("the mug on the table in the living room": on the table, in the living
        room), each grounded on a room, a piece of furniture or a standing place (the other
        things it is said to be near are not places). A place the map lacks ("the mug on the
        bed") is kept, unresolved, for _fetch to report."""
        source = next((g for g in groundings if g.element == "Source"), None)
        if source is not None or theme is None:
            return [] if source is None else [source]
        wheres = []
        for part in _LOCATIVE.split(theme.text)[1:]:
            where = ground_element("Source", part, entities)
            place = _entity(where)
            if (place is not None and place.id.startswith(("area:", "furniture:", "place:"))) or (
                where.status == "unresolved" and where.unknown_words
            ):
                wheres.append(where)
        return wheres

    def _places_named(self, source: Grounding) -> list[Entity]:
        """Every place a Source may name: its grounding, or where the words fit several places
        equally well, all of them ("the table": the dining table and the coffee table)."""
        place = _entity(source)
        if place is None or ":" not in place.id:
            return []
        if source.entity is not None or not source.candidates:
            return [place]
        best = max(score for _, score in source.candidates)
        return [e for e, score in source.candidates if score >= best - 1e-9 and ":" in e.id]

    def _on_or_in(self, entity: Entity, place: Entity) -> bool | None:
        """Whether `entity` is in a room or on (within 0.3 m of the footprint of) a piece of
        furniture; None when that cannot be told (the thing in hand has no position)."""
        kind, _, name = place.id.partition(":")
        if entity.position_m is None:
            return None
        if self._is_area(place):
            return self._is_at(entity, place)
        plan = self._world.floor_plan
        box = next((b for b in plan.furniture if b.name == name), None) if plan is not None else None
        if kind not in ("furniture", "place") or box is None:
            return self._is_at(entity, place)
        return box.footprint_contains(entity.position_m[0], entity.position_m[1], 0.3)

    def _find(
        self, plan: Plan, theme: Grounding | None, *, source: Grounding | None = None, carry: bool = True
    ) -> tuple[Entity, Grounding] | None:
        """The object a phrase asks for, with its grounding as resolved (a colour said picks among
        things alike), where it is one the robot may go to; None with `plan.problem` set where it
        is vague, unknown, one of several alike (asked which), not where the words put it, or
        (`carry`) more than one to carry."""
        entity = _entity(theme)
        said = _text(theme)
        if entity is None and said.lower() in _VAGUE:  # "can you get me some", "bring it" out of the blue
            plan.problem = f'I do not know what you mean by "{said}"'
            return None
        theme, conflict = self._resolve_colour(theme)
        if conflict is not None:
            plan.problem = conflict
            return None
        entity = _entity(theme) or entity
        tied = _tied_objects(theme)
        if (likelier := self._likelier(tied)) is not None:  # searched on from there, if need be
            entity, tied = likelier, []
            theme = replace(theme, status="grounded", entity=entity) if theme is not None else None
        if entity is None or not (entity.id.startswith("object:") or tied):
            unseen = self._unseen_class(theme)
            if unseen is not None and theme is not None:  # the map has no mug yet: look for one
                return Entity(f"{MAP_OBJECT}unseen", unseen, (unseen,), None), theme
            plan.problem = f"I cannot find {said}"
            return None
        asked = _count_asked(said)
        if asked is not None and carry:
            # "bring me two mugs": the robot carries one thing, and should not say it brings two
            known = sum(
                1 for e in self._world.entities() if e.id.startswith("object:") and e.type == entity.type
            ) + (self._will_hold is not None and self._will_hold.type == entity.type)
            known = max(known, len(tied))  # "two cans": the soup can and the coffee can
            if known < asked:
                what = entity.names()[0] if known == 1 else said.split()[-1]
                plan.problem = f"I know of only {number_to_words(known)} {what}"
            else:
                plan.problem = "I can carry only one thing at a time: ask me for them one by one"
            return None
        thing = _LOCATIVE.split(said)[0]  # "the mug", of "the mug on the table in the living room"
        unknown = _unknown_words(theme)
        none_such = f"I know of no {_bare_noun_phrase(thing)}. " if unknown else ""
        if len(tied) > 1 and theme is not None and theme.category is not None:
            plan.problem = f"Which would you like: {_either(tied)}?"  # "something to eat"
            plan.ask = theme.element
            return None
        if len(tied) > 1 and theme is not None:  # "bring me the can" with two cans known: ask
            plan.problem = f"{none_such}Which {_head_noun(said)} do you mean: {_either(tied)}?"
            plan.ask = theme.element
            return None
        if theme is not None and theme.category is not None:
            # "something to drink", the one drink known: named from now on ("pick up the water bottle")
            theme = replace(theme, text=_name_of(entity))
            plan.frame = plan.frame.with_elements(
                [(k, theme.text if k == theme.element else v) for k, v in plan.frame.items]
            )
            plan.chosen = entity
        if unknown and theme is not None:  # "bring me the bottle of wine": not the water bottle unasked
            plan.suggestion = f"the {entity.names()[0]}"
            plan.problem = f"{none_such}Do you mean {plan.suggestion}?"
            plan.ask = theme.element
            return None
        for said_where in self._wheres(theme, [] if source is None else [source], self._world.entities()):
            where = replace(
                said_where, text=re.sub(r"^(?:from|out of|off(?: of)?)\s+", "", _text(said_where), flags=re.I)
            )
            places = self._places_named(said_where)
            if not places:  # "take the mug on the bed" in a home without one: not fetched from elsewhere
                bare = _text(said_where, bare=True)
                plan.problem = f"I do not know where {bare} {be_for(bare)}"
                return None
            if all(self._on_or_in(entity, p) is False for p in places):
                # "bring me the mug from the living room" with the only mug in the dining area: say
                # so rather than fetch it from elsewhere as if it were what was asked
                be = be_for(thing)
                plan.problem = (
                    f"{thing} {be} not {self._at_phrase(where, places[0])}: "
                    f"{'they' if be == 'are' else 'it'} {be} {self._world.describe_location(entity)}"
                )
                return None
        assert theme is not None
        return entity, theme

    def _fetch(
        self, plan: Plan, theme: Grounding | None, *, source: Grounding | None = None
    ) -> Grounding | None:
        """Steps to go to the thing a phrase asks for and pick it up; its grounding as resolved
        (None with `plan.problem` set where it cannot be had)."""
        found = self._find(plan, theme, source=source)
        if found is None:
            return None
        entity, theme = found
        if entity.position_m is None:  # a thing of a class the map has not seen yet
            plan.steps.append(
                Step(
                    f"look for {_text(theme)}",
                    Say(text=f"I have not seen {_indefinite(entity.type)} yet. I will look for one."),
                    search=Search(entity.type),
                )
            )
            return theme
        if self._go(plan, theme, "go to") is None:
            return None
        on = self._world.locate(entity).near
        if on is not None:
            self._taken_from[entity.id] = on
        search = None
        if entity.id.startswith(MAP_OBJECT):  # where the map saw it: looked for if it is not there now
            search = Search(entity.type, (entity.position_m[0], entity.position_m[1]))
        plan.steps.append(
            Step(f"pick up {_text(theme)}", PickUp(target=self._world.pick_target(entity)), search=search)
        )
        return theme

    def _likelier(self, tied: Sequence[Entity]) -> Entity | None:
        """Of map objects of one class that a phrase names alike ("the mug", seen at two spots:
        the map cannot tell them apart by name), the most probable; None for anything else."""
        if len(tied) < 2 or not all(e.id.startswith(MAP_OBJECT) and e.type == tied[0].type for e in tied):
            return None

        def probability(entity: Entity) -> float:
            obj = self._world.map_object(entity)
            return 0.0 if obj is None else obj.probability

        return max(tied, key=probability)

    def _unseen_class(self, theme: Grounding | None) -> str | None:
        """The map's class a phrase names where the robot knows the objects from its map and the
        map holds none of it ("the banana" before any was seen), else None."""
        if theme is None or self._world.objects_from != "map" or self._world.semantic_map is None:
            return None
        words = re.findall(r"[a-z]+", _LOCATIVE.split(_text(theme, bare=True).lower())[0])
        for cls in sorted(self._world.map_classes(), key=lambda c: -len(c.split())):
            n = len(cls.split())
            if words[-n:] == cls.split() or (n == 1 and words and words[-1] == f"{cls}s"):
                return cls
        return None

    def _put_back(self, plan: Plan, theme: Grounding | None) -> None:
        """ "put it back": onto the furniture the object was on when the console picked it up."""
        held = self._will_hold if self._will_hold is not None else _entity(theme)
        origin = None if held is None else self._taken_from.get(held.id)
        place = next((e for e in self._world.entities() if e.id == f"furniture:{origin}"), None)
        if held is None or place is None:
            what = "it" if held is None else f"the {held.names()[0]}"
            plan.problem = f"I do not know where {what} was"
            return
        self._put(plan, Grounding("Goal", f"on the {origin}", "grounded", place, 1.0))

    def _colours_said(self, said: str) -> list[str]:
        """The colour terms said among a noun phrase's own words ("the blue mug" -> ["blue"];
        "the mug on the red table" -> [])."""
        phrase = _POSTMODIFIER.split(said.lower())[0]
        words = {"grey" if w == "gray" else w for w in re.findall(r"[a-z]+", phrase)}
        return sorted(words & COLOUR_TERMS)

    def _resolve_colour(self, grounding: Grounding | None) -> tuple[Grounding | None, str | None]:
        """A colour said among the phrase's own words: `grounding` on the candidate of that
        colour where its entity has another ("the yellow bottle": the mustard bottle, not the
        water bottle the bare noun names), or why none fits ("the blue mug" and the only mug is
        red: "I know of no blue mug: the coffee mug is red"). The grounding as it is and no
        problem where no colour is said or the thing's colour is unknown."""
        entity = _entity(grounding)
        if grounding is None or entity is None:
            return grounding, None
        asked = self._colours_said(_text(grounding))
        actual = self._world.colour_of(entity) if asked else None
        if actual is None or actual in asked:
            return grounding, None
        for other, score in grounding.candidates:
            if other.id != entity.id and self._world.colour_of(other) in asked:
                return replace(grounding, status="grounded", entity=other, confidence=score), None
        return grounding, f"I know of no {' '.join(asked)} {entity.type}: the {entity.names()[0]} is {actual}"

    def _deliver(self, plan: Plan, target: Grounding | None, theme: Grounding | None) -> None:
        entity = _entity(target)
        if target is None or entity is None or entity.id == USER.id:
            place = self._world.user_place
            if place is None:
                plan.problem = "I do not know where you are"
                return
            plan.steps.append(
                Step("come back to you", GoTo(x_m=place.x_m, y_m=place.y_m, yaw_rad=place.yaw_rad))
            )
            # Handing over: the robot holds it out; "release it" puts it down.
            thing = _text(theme)
            plan.steps.append(
                Step(f"hand over {thing}", Say(text=f"Here is {thing}. Please take it."), handed=thing)
            )
            return
        self._put(plan, target)

    def _put(self, plan: Plan, goal: Grounding | None) -> None:
        entity = _entity(goal)
        surface = self._surface_in(entity) if entity is not None else None
        if goal is not None and entity is not None and surface is not None:
            # "bring the mug to the living room": onto furniture of that room, from its place
            # (where the room's own place has nothing to put things on within reach)
            stand = replace(goal, text=f"the {surface.names()[0]}", entity=surface)
            if self._go(plan, stand, "go to") is None:
                return
            name = surface.id.removeprefix("furniture:")
            plan.steps.append(Step(f"put it on the {name} {self._at_phrase(goal, entity)}", PutDown(on=name)))
            return
        if self._go(plan, goal, "go to") is None or entity is None or goal is None:
            return
        # onto the furniture itself, also when the goal came as its standing place ("go to the couch and put it there")
        target = self._as_furniture(entity)
        on = target.id.removeprefix("furniture:") if target.id.startswith("furniture:") else None
        plan.steps.append(Step(f"put it {self._at_phrase(goal, target)}", PutDown(on=on)))  # "in the kitchen"

    # --- execution -----------------------------------------------------------------------

    def plan_all(self, frames: list[CommandFrame]) -> list[Plan]:
        """Plan every frame against the current world; "me" is where the robot is now."""
        odom = self._runtime.backend.latest_odometry
        self._will_be = None if odom is None else (odom.pose.x_m, odom.pose.y_m, odom.pose.yaw_rad)
        self._driven = False
        if odom is not None:
            self._world.user_place = Place(
                name="you", x_m=odom.pose.x_m, y_m=odom.pose.y_m, yaw_rad=odom.pose.yaw_rad
            )
        entities = self._world.entities()
        plans: list[Plan] = []
        held = getattr(self._runtime.backend, "holding", None)
        # the object in hand is not on the map (it rides on the robot) but commands name it
        self._will_hold = None
        if held is not None:
            self._will_hold = Entity(
                f"object:{held.id}", held.semantic_class, (held.name, held.semantic_class), None
            )
            entities = [*entities, self._will_hold]
        if time.monotonic() - self._named_at_s > self.MEMORY_S:  # that conversation is over
            self.forget()
        # "put it on the sofa" with the mug in hand: "it" is the mug; else what was named last
        earlier = _recalled(self._last_thing, entities)  # of a command before this one
        antecedent = (
            None
            if self._will_hold is None
            else Grounding("Theme", f"the {self._will_hold.names()[0]}", "grounded", self._will_hold, 1.0)
        )
        # the last place named: "go to the kitchen and wait there" (or in a command before)
        there = recalled_place = _recalled(self._last_place, entities)
        try:
            for frame in (part for f in frames for part in _split_coordination(f, entities)):
                said = ground_frame(frame, entities)
                # "where is the banana" - "bring it to me": an "it" with nothing named before it in
                # this command is the thing named last ("this" is not: "is this the kitchen")
                # ("put it down" with nothing in hand is not a trip to fetch it)
                before = None if _is_putting_down(frame) else earlier
                resolved = [
                    _resolve_anaphor(g, antecedent)
                    if antecedent is not None
                    else _resolve_anaphor(g, before, pronouns=_PERSONAL_PRONOUNS)
                    for g in said
                ]
                recalled = [
                    (g.element, g.entity)
                    for g, was in zip(resolved, said, strict=True)
                    if antecedent is None and g is not was and g.entity is not None
                ]
                # "how many chairs are there": the "there" that says something exists names no place
                # (in a command of its own; "go to the kitchen and tell me how many chairs are there" counts there)
                counted = (frame.get("Theme") or "").lower().startswith("how many ")
                place = None if counted and there is recalled_place else there
                # ("over there" after a command before points somewhere: it is not the place named then)
                said_there = _THERE if place is recalled_place else _THERE_POINTED
                groundings = [
                    self._in_area_said(_resolve_there(g, place, words=said_there), entities) for g in resolved
                ]
                groundings = self._theme_at_source(groundings, entities)
                if recalled:  # named in the reply: "I will bring the banana to you"
                    element, entity = recalled[0]
                    frame = frame.with_elements(
                        [(k, _name_of(entity) if k == element else v) for k, v in frame.items]
                    )
                # whether the frame before ends handing something over, which a Bringing may put
                # down first (a hand-over of a command before leaves the hand full)
                last = plans[-1].steps[-1] if plans and plans[-1].steps else None
                self._handed_over = last is not None and last.handed is not None
                plan = self.plan(frame, groundings)
                if (
                    last is not None
                    and last.handed
                    and plan.steps
                    and isinstance(plan.steps[0].command, PutDown)
                ):
                    # the hand-over before it is put down at once: not "Please take it"
                    put = Say(text=f"Here is {last.handed}. I will put it down here.")
                    plans[-1].steps[-1] = replace(last, command=put)
                if recalled and plan.problem is None:
                    plan.chosen = recalled[0][1]
                plans.append(plan)
                theme = next((g for g in groundings if g.element == "Theme"), None)
                moved: dict[str, tuple[float, float, float]] = {}  # object id -> where it is put down
                pose = self._will_be
                # a hand-over keeps the object in hand ("release it" frees it)
                for step in plan.steps:
                    pose = _after(pose, [step])
                    if isinstance(step.command, PickUp):
                        self._will_hold = _entity(theme)
                    elif isinstance(step.command, PutDown):
                        if self._will_hold is not None and pose is not None:
                            moved[self._will_hold.id] = (pose[0], pose[1], 0.0)
                        self._will_hold = None
                antecedent = next(
                    (
                        g
                        for g in groundings
                        if g.element in OBJECT_ELEMENTS
                        and (_entity(g) is not None or frame.mood == "statement")
                    ),
                    antecedent,
                )
                places = [g for g in groundings if g.element in _PLACE_ELEMENTS and _entity(g) is not None]
                there = places[-1] if places else there
                if (
                    antecedent is not None
                    and antecedent.status == "grounded"
                    and antecedent.entity is not None
                ):
                    self._last_thing = antecedent
                    self._named_at_s = time.monotonic()
                if there is not None and _entity(there) is not None:
                    self._last_place = there
                    self._named_at_s = time.monotonic()
                if moved:
                    # "bring the mug to the kitchen and then bring it to the living room": later
                    # frames fetch it from where this one puts it down (by the robot), not where it was
                    entities = [_moved(e, moved) for e in entities]
                    if antecedent is not None and antecedent.entity is not None:
                        antecedent = replace(antecedent, entity=_moved(antecedent.entity, moved))
                self._driven = self._driven or any(isinstance(st.command, GoTo) for st in plan.steps)
                self._will_be = pose
        finally:
            self._will_hold = None
            self._will_be = None
        return plans

    def run(self, frames: list[CommandFrame], *, announce: str | None = None) -> list[Plan]:
        """Plan all frames, then execute them in the background (replacing any running task)."""
        plans = self.plan_all(frames)
        self.start(plans, announce=announce)
        return plans

    def start(self, plans: list[Plan], *, announce: str | None = None) -> None:
        """Execute ``plans`` in the background, replacing any running task."""
        self.cancel()
        self._cancel.clear()
        self.last_result = None
        self.current = "starting"
        self.task = [describe(p.frame) for p in plans if p.steps and not p.problem]
        self._thread = threading.Thread(
            target=self._execute, args=(plans, announce), name="executor", daemon=True
        )
        self._thread.start()

    def doing(self, *, asked: str | None = None) -> str:
        """ "what are you doing": the running task ("I am bringing the mug to you."), else that
        the robot waits (and how its last task ended, where it did not end well). `asked` "busy"
        ("are you busy": "Yes. I am ...") or "done" ("are you done": "No. I am ...") answers yes
        or no first."""
        busy, idle = {"busy": ("Yes. ", "No."), "done": ("No. ", "Yes.")}.get(
            asked or "", ("", "Nothing at the moment.")
        )
        if self.current is not None:
            doing = [progressive(t) for t in self.task] or ["answering your question"]
            return f"{busy}I am {_either_words(doing, 'and then')}."
        ended = self.last_result
        stopped = f" My last task stopped: {ended}." if ended and ended != "done" else ""
        return f"{idle}{stopped} What can I do for you?"

    def wait(
        self,
        timeout_s: float,
        *,
        on_tick: Callable[[], None] | None = None,
        cancel: threading.Event | None = None,
    ) -> bool:
        """Wait for the running task, if any, to end: True when it ended within `timeout_s`
        (False when `cancel` was set first). `on_tick` is called about every 0.1 s meanwhile."""
        deadline = time.monotonic() + timeout_s
        while True:
            thread = self._thread
            if thread is None or not thread.is_alive():
                return True
            if (cancel is not None and cancel.is_set()) or time.monotonic() > deadline:
                return False
            if on_tick is not None:
                on_tick()
            thread.join(timeout=0.1)

    def cancel(self) -> None:
        self._cancel.set()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=2.0)

    def _say(self, text: str) -> None:
        self._runtime.send(Say(text=text), source="executor")

    def _execute(self, plans: list[Plan], announce: str | None) -> None:
        if announce:
            self._say(announce)
        for plan in plans:
            if plan.problem:
                self._say(f"Sorry, {plan.problem}.")
                self.last_result = plan.problem
                self.current = None
                return
            for step in plan.steps:
                if self._cancel.is_set():
                    self.current = None
                    return
                self.current = step.description
                self._runtime.events.add("task", step.description)
                if not self._do(step):
                    self.current = None
                    return
            if plan.answer:
                self._say(self._answer_now(plan))
        self.current = None
        self.last_result = "done"

    def _answer_now(self, plan: Plan) -> str:
        """The plan's answer, asked of the map again now that the steps before it are done."""
        if plan.recheck is None:
            return plan.answer or ""
        try:
            return plan.recheck()
        except Exception:  # the map changed under it: what was planned still holds
            log.exception("answer could not be asked again")
            return plan.answer or ""

    def _do(self, step: Step, *, until: Callable[[], object] | None = None) -> bool:
        """Send the step's command (a GoTo: and wait for the goal, or until `until()` is true);
        False, said why, where it failed or the task was cancelled or stopped."""
        if self._runtime.gate.estop_engaged:
            self.last_result = "aborted: emergency stop"
            return False
        result = self._runtime.send(step.command, source="executor")
        if step.search is not None and isinstance(result.applied, Stop):
            # not where the map had it: looked for
            what = step.search.semantic_class
            self._say(f"The {what} is not where I saw it. I will look for it.")
            return self._search(step.search)
        if step.search is not None and isinstance(step.command, Say):  # "I have not seen a mug yet"
            return self._search(step.search)
        if step.follow is not None:
            from .people_feature import follow_entity

            outcome = follow_entity(self._runtime, self._world.entities, step.follow, self._cancel)
            if outcome == "lost":
                self._say(f"Sorry, I lost sight of {step.description.removeprefix('follow ')}.")
            self.last_result = "aborted: emergency stop" if outcome == "estop" else f"follow: {outcome}"
            return False
        if isinstance(step.command, Say):
            return True
        if result.applied is None or isinstance(result.applied, Stop):
            reason = result.reason or "it failed"
            self._say(f"Sorry, I could not {step.description}: {reason}.")
            self.last_result = reason
            return False
        if isinstance(step.command, GoTo):
            return self._wait_for_goal(step, until=until)
        return True

    def _search(self, search: Search) -> bool:
        """Look for a thing of `search`'s class and pick it up (not `search.pick`: go to it) at
        the poses `SEARCH_POLICY` gives: from where the map's other candidates are seen
        (likeliest first), then from the standing places (nearest first), until the map holds one
        it saw during the search at `SEARCH_MIN_PROBABILITY` or more, maybe on the way; then to
        it, and PickUp. False (said why) where none is found, it cannot be picked up, or the task
        is cancelled or stopped."""
        from perception.semantic_map import search_looks, standing_places

        what = search.semantic_class
        semantic_map, floor_plan = self._world.semantic_map, self._world.floor_plan
        odom = self._runtime.backend.latest_odometry
        if semantic_map is None or floor_plan is None or odom is None:
            self._say(f"Sorry, I cannot look for the {what}: I have no map to look with.")
            self.last_result = "no map to search with"
            return False
        tried = [search.tried_m] if search.tried_m is not None else []
        seen_before = {o.id: o.n_seen for o in semantic_map.where_is(what)}
        looks = search_looks(
            semantic_map,
            what,
            robot_xy=(odom.pose.x_m, odom.pose.y_m),
            places=standing_places(floor_plan),
            tried=tried,
            policy=SEARCH_POLICY,
        )

        def seen() -> MapObject | None:
            return self._sighting(what, seen_before, tried)

        remaining = iter(looks)
        found = seen()  # on its way to where the map had it, maybe
        while True:
            if found is None:  # on to the next pose to look from
                look = next(remaining, None)
                if look is None:
                    break
                step = Step(f"look for the {what}", GoTo(x_m=look.x_m, y_m=look.y_m, yaw_rad=look.yaw_rad))
                if not self._do(step, until=seen) or not self._pause(SEARCH_LOOK_S, until=seen):
                    return False
                found = seen()  # on the way there, or there
                continue
            entity = Entity(f"{MAP_OBJECT}{found.id}", what, (what,), found.position_m)
            stand = self._world.locate(entity).place
            x, y = found.position_m[0], found.position_m[1]
            self._runtime.events.add("task", f"found {_indefinite(what)} at ({x:.2f}, {y:.2f})")
            self._say(f"I found {_indefinite(what)} {self._world.describe_location(entity)}.")
            if stand is not None and not self._do(
                Step(f"go to the {what}", GoTo(x_m=stand.x_m, y_m=stand.y_m, yaw_rad=stand.yaw_rad))
            ):
                return False
            if not search.pick:  # found, and shown where it is
                return True
            result = self._runtime.send(PickUp(target=what), source="executor")
            if result.applied is None:
                self._say(f"Sorry, I could not pick up the {what}: {result.reason or 'it failed'}.")
                self.last_result = result.reason or "refused"
                return False
            if not isinstance(result.applied, Stop):
                return True
            tried.append((x, y))  # seen, and not to be had from there: on with the search
            found = None
        self._say(f"Sorry, I could not find {_indefinite(what)}.")
        self.last_result = f"no {what} found"
        return False

    def _sighting(
        self, what: str, seen_before: dict[int, int], tried: Sequence[tuple[float, float]]
    ) -> MapObject | None:
        from perception.semantic_map import sighting

        semantic_map = self._world.semantic_map
        if semantic_map is None:
            return None
        return sighting(
            semantic_map, what, seen_before=seen_before, tried=tried,
            min_probability=SEARCH_MIN_PROBABILITY, tried_m=SEARCH_POLICY.tried_m,
        )  # fmt: skip

    def _pause(self, seconds: float, *, until: Callable[[], object]) -> bool:
        """Wait `seconds` or until `until()` is true; False where the task was cancelled or the
        emergency stop engaged meanwhile."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not until():
            if self._cancel.is_set():
                return False
            if self._runtime.gate.estop_engaged:
                self.last_result = "aborted: emergency stop"
                return False
            time.sleep(0.1)
        return True

    def _wait_for_goal(self, step: Step, *, until: Callable[[], object] | None = None) -> bool:
        backend = self._runtime.backend
        deadline = time.monotonic() + GOAL_TIMEOUT_S
        time.sleep(0.05)
        while time.monotonic() < deadline:
            if until is not None and until():
                return True  # what the robot went for is had on the way: the next goal replaces this
            if self._cancel.is_set():
                self._runtime.send(Stop(reason="task cancelled"), source="executor")
                return False
            if self._runtime.gate.estop_engaged:
                self.last_result = "aborted: emergency stop"
                return False
            status = backend.goal_status
            if status == "reached":
                return True
            if status in ("blocked", "unreachable"):
                self._say(f"Sorry, I could not {step.description}: the way is {status}.")
                self.last_result = status
                return False
            if status is None:  # a backend that cannot tell: trust the command
                return True
            time.sleep(0.05)
        self._runtime.send(Stop(reason="goal timeout"), source="executor")
        self._say(f"Sorry, I could not {step.description} in time.")
        return False


def _resolve_anaphor(
    grounding: Grounding, antecedent: Grounding | None, *, pronouns: frozenset[str] | set[str] = _ANAPHORS
) -> Grounding:
    """ "it" / "them" (`pronouns`) in a later frame of the same command is the object named
    before it ("take the mug and put it on the sofa"): that grounding, under this element's
    name; "what colour is it" asks of it as the Category."""
    words = grounding.text.lower().split()
    if antecedent is None or grounding.status != "unresolved" or not words or words[-1] not in pronouns:
        return grounding
    if grounding.element not in _ANAPHOR_ELEMENTS or len(words) > 2:
        return grounding
    return replace(antecedent, element=grounding.element)


def _is_putting_down(frame: CommandFrame) -> bool:
    """ "put it down", "put it back", "release it": a Placing with no Goal, or a Releasing."""
    return frame.frame == "Releasing" or (frame.frame == "Placing" and not frame.get("Goal"))


def _recalled(memory: Grounding | None, entities: Sequence[Entity]) -> Grounding | None:
    """A grounding of an earlier command with its entity as the map has it now (it may have
    moved); None where the map no longer has it."""
    if memory is None:
        return None
    known = {e.id: e for e in entities}
    if memory.entity is None:  # "the kitchen": the place to stand in it and the area, as one
        return memory if memory.candidates and all(e.id in known for e, _ in memory.candidates) else None
    now = known.get(memory.entity.id)
    return None if now is None else replace(memory, entity=now)


#: a "there" that names the place said before it; "over there" points somewhere (a gesture) unless
#: the place was said in the same command
_THERE = ("there", "in there")
_THERE_POINTED = (*_THERE, "over there")


def _resolve_there(
    grounding: Grounding, place: Grounding | None, *, words: tuple[str, ...] = _THERE_POINTED
) -> Grounding:
    """ "there" (`words`) as a place element is the place named before it in the same command."""
    if place is None or grounding.element not in _PLACE_ELEMENTS or grounding.entity is not None:
        return grounding
    if grounding.text.strip().lower() not in words:
        return grounding
    return replace(place, element=grounding.element)


def _heads(name: str) -> tuple[str, str]:
    """What a name counts as: itself and its head noun, without a number ("chair 2" -> "chair";
    "tomato soup can" -> "tomato soup can", "can")."""
    bare = re.sub(r"[\s_]+\d+$", "", name.lower().replace("_", " ")).strip()
    return bare, bare.rsplit(" ", 1)[-1]


def _after(
    pose: tuple[float, float, float] | None, steps: Sequence[Step]
) -> tuple[float, float, float] | None:
    """Where `steps` leave a robot that starts at (x, y, yaw) `pose` (None: unknown, stays so)."""
    for step in steps:
        if isinstance(step.command, GoTo) and pose is not None:
            cmd = step.command
            pose = (cmd.x_m, cmd.y_m, pose[2] if cmd.yaw_rad is None else cmd.yaw_rad)
    return pose


#: Furniture classes things are put on ("bring the mug to the living room": onto one of them)
SURFACE_CLASSES = frozenset(
    ["table", "counter", "desk", "shelf", "bookshelf", "couch", "sofa", "nightstand", "dresser", "cabinet"]
)


def _moved(entity: Entity, moved: dict[str, tuple[float, float, float]]) -> Entity:
    """`entity` at the position the planned steps put it down at, if they move it."""
    return replace(entity, position_m=moved[entity.id]) if entity.id in moved else entity


def _same_pose(pose: tuple[float, float, float], place: Place) -> bool:
    """Whether (x, y, yaw) is where `place` stands the robot (10 cm, 5 degrees)."""
    x, y, yaw = pose
    facing = place.yaw_rad is None or math.cos(yaw - place.yaw_rad) > math.cos(math.radians(5))
    return math.hypot(x - place.x_m, y - place.y_m) < 0.1 and facing


def _count_asked(said: str) -> int | None:
    """How many things a noun phrase asks for when it is more than one ("two mugs", "the 3
    cups", "both books"), else None ("the mug", "one of the cups", "some water")."""
    m = re.match(r"(?:the\s+|my\s+|your\s+)?(both|\d+|[a-z]+(?:[\s-][a-z]+)?)\b", said.lower())
    if m is None:
        return None
    word = m.group(1)
    if word == "both":
        return 2
    if word.isdigit():
        return int(word) if int(word) > 1 else None
    n = next((n for phrase, n in _NUMBER_WORDS if re.match(rf"{phrase}\b", word.replace("-", " "))), None)
    return n if n is not None and n > 1 else None


def _number(text: str) -> float | None:
    """The first number said in `text`, as digits ("45") or words ("ninety"), or None."""
    if m := re.search(r"\d+(?:\.\d+)?", text):
        return float(m.group())
    return next((float(n) for phrase, n in _NUMBER_WORDS if re.search(rf"\b{phrase}\b", text)), None)


def _degrees(text: str) -> float | None:
    """The angle said in an Angle element ("by 45 degrees", "by ninety degrees"), or None."""
    return _number(text.lower())


def _metres(text: str) -> float | None:
    """The distance said in a Distance element ("2 meters", "fifty centimetres"), or None."""
    text = text.lower()
    number = _number(text)
    if number is None and re.search(r"\b(a|one)\b", text):
        number = 1.0
    if number is None:
        return None
    if re.search(r"\b(?:little|bit|touch)\b", text) and not re.search(r"\d", text):
        return SMALL_MOVE_M  # "a little bit", "a bit"
    unit = next((f for u, f in _UNITS_M.items() if re.search(rf"\b{u}s?\b", text)), 1.0)
    return number * unit


def _name_words(entity: Entity) -> set[str]:
    return {w for n in (*entity.names(), entity.type) for w in re.findall(r"[a-z]+", n.lower())}


def _unknown_words(grounding: Grounding | None) -> list[str]:
    """The words that say what a thing is that name nothing on the map ("the bottle of wine":
    wine; "the mug on the bed", "the book with the blue cover": none, those words say where it
    is or what it has)."""
    if grounding is None:
        return []
    # the thing's own words: "to the head of the table" -> "the table"
    said = after_relation(_RELATION.sub("", grounding.text.strip().lower()))
    own = set(re.findall(r"[a-z]+", _WHAT_ENDS.split(said)[0]))
    return [w for w in grounding.unknown_words if w in own or w.rstrip("s") in own]


def _bare_noun_phrase(said: str) -> str:
    """ "the bottle of wine" -> "bottle of wine", "your favourite mug" -> "favourite mug": after
    "I know of no"."""
    return re.sub(r"^(?:the|a|an|my|your|his|her|our|their|this|that|some|any)\s+", "", said, flags=re.I)


def _name_of(entity: Entity) -> str:
    """ "the dining table", "the dining area", "chair 1" (a numbered piece takes no article)."""
    name = entity.names()[0]
    if entity.id.startswith("area:"):
        return area_phrase(entity.id.removeprefix("area:"))
    return name if name[-1].isdigit() else f"the {name}"


def _either_words(parts: Sequence[str], last: str = "or") -> str:
    """ "a, b or c" ("and then" for steps: "bringing the mug to you and then going to the kitchen")."""
    return parts[0] if len(parts) == 1 else f"{', '.join(parts[:-1])} {last} {parts[-1]}"


def _either(entities: Sequence[Entity]) -> str:
    """ "the dining table or the coffee table", "chair 1, chair 2 or chair 3"."""
    return _either_words([_name_of(e) for e in entities])


def _head_noun(said: str) -> str:
    """The noun a question about an ambiguous phrase asks with: its head, singular ("to the
    table" -> "table", "the beer cans in the kitchen" -> "can")."""
    return phrase_head(_RELATION.sub("", said.strip())) or "one"


def _tied_objects(grounding: Grounding | None) -> list[Entity]:
    """The things an ambiguous phrase names equally well ("the can": the tomato soup can and
    the coffee can; the furniture "the coffee" also names is not among them); [] otherwise."""
    if grounding is None or grounding.entity is not None:
        return []
    return [e for e, _ in grounding.candidates if e.id.startswith("object:")]


def _entity(grounding: Grounding | None) -> Entity | None:
    if grounding is None:
        return None
    if grounding.entity is not None:
        return grounding.entity
    if grounding.status == "ambiguous" and grounding.candidates:
        return grounding.candidates[0][0]
    return None


#: Where a thing's own words say where it is: "the mug | on the table | in the living room"
_LOCATIVE = re.compile(
    r"\s+(?=(?:on|in|at|inside|from|off|under|behind|beside|near|next to|in front of|on top of)\s)",
    re.IGNORECASE,
)
#: Goals that are no place to look up ("take out the garbage": Goal "out")
_ADVERBIAL_GOALS = frozenset(
    ["out", "away", "outside", "inside", "up", "down", "back", "upstairs", "downstairs"]
)
#: Where a noun phrase's own words end ("the mug | on the red table", "the cup | that is blue")
_MODIFIER_STARTS = r"on|in|at|near|from|with|by|under|next|to|beside|behind|inside|that|which|who"
_POSTMODIFIER = re.compile(rf"\b(?:{_MODIFIER_STARTS}|of)\b")
#: Where the words that say what a thing is end: as _POSTMODIFIER, but "a bottle of wine" is one
_WHAT_ENDS = re.compile(rf"\b(?:{_MODIFIER_STARTS})\b")
#: Words a place phrase may start with to say where something is
_PLACE_PREPOSITIONS = frozenset(
    [
        "at",
        "in",
        "on",
        "onto",
        "into",
        "inside",
        "near",
        "next",
        "beside",
        "behind",
        "under",
        "by",
        "close",
        "across",
        "along",
        "around",
        "through",
        "past",
        "towards",
        "toward",
        "to",
        "from",
        "outside",
        "above",
        "below",
    ]
)
_LEADING_PREPOSITIONS = ("for", "at", "of", "to", "into", "in", "on", "onto", "inside", "towards", "toward")
# How a phrase relates to the thing it names: "next to the door", "straight to the kitchen",
# "to the left of the table", "with me" -> "the door", "the kitchen", "the table", "me".
_RELATION = re.compile(
    r"^(?:(?:over|straight|right|back|up|down)\s+)?"
    r"(?:next to|close to|in front of|front of|(?:to |on |at )?the (?:left|right|side|front|back|end|far end|middle|"
    r"center|centre) of|for|at|of|to|into|in|on|onto|inside|towards|toward|near|behind|beside|by|along|through|"
    r"around|with|from|across|past|under)\s+",
    re.IGNORECASE,
)


def _text(grounding: Grounding | None, *, bare: bool = False) -> str:
    """The element's words for a reply, in the robot's person; an object (or, with `bare`, any
    element) keeps no leading preposition ("look for my keys" -> "your keys", "go to the
    bedroom" -> "the bedroom")."""
    if grounding is None:
        return "it"
    words = grounding.text.split()
    if bare:  # "near the tv" -> "the tv"
        rest = _RELATION.sub("", " ".join(words), count=1).split()
        words = rest or words
    elif (
        grounding.element in OBJECT_ELEMENTS and len(words) > 1 and words[0].lower() in _LEADING_PREPOSITIONS
    ):
        words = words[1:]
    swap = {"me": "you", "my": "your", "i": "you"}
    return " ".join(swap.get(w.lower(), w) for w in words)


_WHAT = {"what", "which", "what objects", "which objects", "what things", "anything", "something"}


def _asks_what(text: str | None) -> bool:
    return (text or "").strip().lower() in _WHAT


def _split_coordination(frame: CommandFrame, entities: Sequence[Entity]) -> list[CommandFrame]:
    """ "bring me the banana and the book": one errand per object (the robot carries one thing
    at a time); "go to the kitchen, the bedroom and the hall": one trip per place. Split only
    where every part names a different object (place) of the map, so names with "and" in them
    stay whole."""
    elements: tuple[str, ...]
    kinds: tuple[str, ...]
    if frame.frame in ("Motion", "Arriving"):
        elements, kinds = ("Goal",), ("area:", "place:", "furniture:")
    elif frame.frame in ("Bringing", "Giving", "Taking", "Locating", "Being_located"):
        elements, kinds = ("Theme", "Sought_entity"), ("object:",)
    else:
        return [frame]
    for element in elements:
        text = frame.get(element)
        if not text or not re.search(r"\band\b", text, re.IGNORECASE):
            continue
        if any(" and " in n and n in text.lower() for e in entities for n in e.names()):
            return [frame]  # a name with "and" in it ("salt and pepper")
        parts = [p.strip(" ,") for p in re.split(r",|\band\b", text, flags=re.IGNORECASE) if p.strip(" ,")]
        found = [_entity(ground_element(element, p, entities)) for p in parts]
        ids = [e.id for e in found if e is not None and e.id.startswith(kinds)]
        if len(parts) < 2 or len(ids) != len(parts) or len(set(ids)) != len(ids):
            return [frame]
        return [
            frame.with_elements([(k, part if k == element else v) for k, v in frame.items])
            for part in parts
        ]  # fmt: skip
    return [frame]


def _ago(seconds: float) -> str:
    """ "2 minutes ago", "an hour ago", "3 days ago"."""
    for unit, size in (("day", 86400.0), ("hour", 3600.0), ("minute", 60.0)):
        if seconds >= size:
            n = int(seconds // size)
            return (
                f"{'an' if unit == 'hour' else 'a'} {unit} ago"
                if n == 1
                else f"{number_to_words(n)} {unit}s ago"
            )
    return "just now"


def _indefinite(noun: str) -> str:
    """ "a mug", "an apple"."""
    return f"{'an' if noun[:1].lower() in 'aeiou' else 'a'} {noun}"


def _capital(text: str) -> str:
    return text[:1].upper() + text[1:]
