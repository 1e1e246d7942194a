"""Grounding frame elements on a semantic map, and the WorldModel protocol the console implements.

Each argument span ("the coffee mug on the table") is linked to the map entity its semantic
head names (mug -> the entity whose lexical references include "mug" or "coffee mug"), with
a confidence in [0, 1]. Nothing is guessed silently: a span whose head matches no entity is
`unresolved` and its content words are listed as `unknown_words`; a tie between entities is
`ambiguous` with its candidates; pronouns, directions and manners are `not_a_reference`. A kind
of thing said without a name ("something to drink", "a fruit") grounds on the things of that
kind (:data:`CATEGORIES`), tied where there are several.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import TYPE_CHECKING, Literal, Protocol, runtime_checkable

from .frames import CommandFrame
from .huric import HuricExample

if TYPE_CHECKING:
    from .nlu.parser import ParseResult

__all__ = [
    "Entity",
    "Grounding",
    "StaticWorld",
    "WorldModel",
    "category_of",
    "entities_from_huric",
    "ground_element",
    "ground_frame",
    "ground_result",
    "members_of",
    "phrase_head",
    "something_to",
]

Status = Literal["grounded", "ambiguous", "unresolved", "not_a_reference"]

#: Element types whose fillers are not things in the map.
NON_REFERENTIAL = frozenset(
    {
        "Manner",
        "Speed",
        "Direction",
        "Operational_state",
        "Angle",
        "Distance",
        "Degree",
        "Desired_state",
        "Reason",
    }
)
_DEICTIC = {
    "me",
    "you",
    "us",
    "him",
    "her",
    "them",
    "it",
    "this",
    "that",
    "here",
    "there",
    "one",
    "some",
    "i",
}
_PRONOUNS = {"it", "them", "this", "that", "one", "some", "they", "those", "these"}
_STOP = {
    "the", "a", "an", "my", "your", "his", "her", "our", "their", "this", "that", "these", "those", "some",
    "any", "to", "in", "on", "into", "onto", "at", "of", "for", "from", "near", "with", "by", "and", "or",
    "please", "front", "left", "right", "side", "top", "next", "behind", "under", "over", "inside", "back",
}  # fmt: skip


@dataclass(frozen=True)
class Entity:
    """A thing or place of a semantic map: id, class (`type`), names people use, position.

    `position_m` is (x, y, z) in the map's frame (metres in our worlds; HuRIC's own units for
    its maps), or None when unknown.
    """

    id: str
    type: str
    lexical_references: tuple[str, ...] = ()
    position_m: tuple[float, float, float] | None = None

    def names(self) -> tuple[str, ...]:
        """Lower-case names: the lexical references, else the type split into words."""
        refs = tuple(r.lower() for r in self.lexical_references if r)
        return refs or (self.type.replace("_", " ").lower(),)


@runtime_checkable
class WorldModel(Protocol):
    """What dialogue may ask of the world (the console implements it over its WorldState)."""

    def entities(self) -> Sequence[Entity]:
        """All entities of the current semantic map."""
        ...

    def where_is(self, name: str) -> Entity | None:
        """The most likely entity a name refers to ("mug"), or None."""
        ...

    def who_is(self, track_id: int) -> str | None:
        """The identity of a tracked person ("doctor", "Annie"), or None if unknown."""
        ...


@dataclass(frozen=True)
class Grounding:
    """The link of one frame element to the map."""

    element: str
    text: str
    status: Status
    entity: Entity | None = None
    confidence: float = 0.0
    candidates: tuple[tuple[Entity, float], ...] = ()
    unknown_words: tuple[str, ...] = ()
    category: str | None = None  # the kind asked for without a name ("something to drink": drink)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary (entity id, not the whole entity)."""
        return {
            "element": self.element,
            "text": self.text,
            "status": self.status,
            "entity": self.entity.id if self.entity else None,
            "confidence": round(self.confidence, 3),
            "candidates": [e.id for e, _ in self.candidates],
            "unknown_words": list(self.unknown_words),
            "category": self.category,
        }


#: Words ending in "s" that are not plurals ("this" was read as "thi", an unknown word)
_NOT_PLURAL = frozenset(
    ["this", "does", "thus", "always", "perhaps", "towards", "upstairs", "downstairs", "news"]
)


def _singular(word: str) -> str:
    if word in _NOT_PLURAL or word in _STOP:
        return word
    if len(word) > 4 and word.endswith("ies"):
        return word[:-3] + "y"
    if len(word) > 3 and word.endswith(("ses", "xes", "ches", "shes")):
        return word[:-2]
    if len(word) > 3 and word.endswith("s") and not word.endswith("ss"):
        return word[:-1]
    return word


#: "the second chair" is chair 2: an ordinal is read as the number a name may carry
_ORDINALS = {
    w: str(k)
    for k, w in enumerate(
        ["first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth", "ninth", "tenth"], 1
    )
}


def _words(text: str) -> list[str]:
    words = "".join(c if c.isalnum() else " " for c in text.lower()).split()
    return [_ORDINALS.get(w) or _singular(w) for w in words]


#: Words that begin a noun phrase's modifiers after its head ("the mug | on the table", "the
#: glass | of water", "the book | that is on the shelf"); before the head they are its lead-in.
_POSTMODIFIERS = frozenset(
    [
        "of",
        "on",
        "in",
        "at",
        "near",
        "from",
        "with",
        "by",
        "under",
        "next",
        "to",
        "beside",
        "behind",
        "inside",
        "that",
        "which",
        "who",
        "where",
        "for",
        "off",
        "onto",
        "into",
        "close",
        "above",
        "below",
        "around",
        "across",
        "along",
        "through",
        "between",
        "outside",
        "over",
        "there",
    ]
)


#: Words before a place phrase that say how to get there ("go straight to the kitchen")
_LEAD_INS = frozenset(
    ["straight", "back", "up", "down", "over", "away", "out", "directly", "right", "left", "all", "just"]
)
#: Nouns that name a part of what their "of" names, besides the parser's relational nouns
_PART_NOUNS = frozenset(["head", "foot", "surface"])


def phrase_head(text: str) -> str | None:
    """The head word of a phrase when no parse gives it: the last content word before the first
    modifier that follows one ("the bottle of water on the table" -> "bottle", "to the kitchen"
    -> "kitchen"); after a relational noun the "of" goes on ("to the left side of the table" ->
    "table"). Plurals are made singular. None when the phrase has no content word.

    On the 753 multi-word frame elements of HuRIC it gives the annotated semantic head for 96 %
    (the last content word: 83 %)."""
    from .nlu.analysis import RELATIONAL_NOUNS  # here: dialogue.nlu imports this module

    head = None
    words = _words(text)
    for k, word in enumerate(words):
        if word in _POSTMODIFIERS:
            if head is None:
                continue
            if word == "of" and (head in RELATIONAL_NOUNS or head in _PART_NOUNS):
                head = None  # "the left side | of the table": the table
                continue
            break
        lead_in = head is None and (word in _LEAD_INS or word.endswith("ly")) and words[k + 1 : k + 2] != []
        if word not in _STOP and not (lead_in and words[k + 1] in _POSTMODIFIERS):
            head = word
    return head


def after_relation(text: str) -> str:
    """The part of a phrase after its relational or part noun's "of", where the thing it names
    begins ("to the head of the table" -> "the table", "the left side of the couch" -> "the
    couch"); `text` as it is when it has none."""
    return _relation_prefix().sub("", text, count=1)


@lru_cache(maxsize=1)
def _relation_prefix() -> re.Pattern[str]:
    """A phrase's leading relation up to its "of" ("to the far end of "), compiled once."""
    from .nlu.analysis import RELATIONAL_NOUNS  # here: dialogue.nlu imports this module

    nouns = "|".join(sorted(RELATIONAL_NOUNS | _PART_NOUNS))
    lead = "|".join(sorted(_STOP | {"far", "very"}))  # only where the phrase starts with the relation
    return re.compile(rf"^(?:(?:{lead})\s+)*(?:{nouns})\s+of\s+(?=\S)", re.IGNORECASE)


def _score(words: list[str], head: str, entity: Entity, synonyms: dict[str, tuple[str, ...]]) -> float:
    """How well a span (words, semantic head) names an entity, in [0, 1]."""
    best = 0.0
    phrase = " ".join(words)
    own = entity.names()
    kind = entity.type.replace("_", " ").lower()
    names = (*own, kind)
    synonyms_of = tuple(syn for n in names for syn in synonyms.get(n, ()) if syn not in names)
    # a name outranks a mere type: where a home calls its dining table "the table", "the table"
    # is that one, not the coffee table as well (a type that is also a name counts as a name)
    typed = 1.0 if kind in own else 0.99
    for weight, name in (*((1.0, n) for n in own), (typed, kind), *((0.9, n) for n in synonyms_of)):
        ref = _words(name)
        if not ref:
            continue
        joined = " ".join(ref)
        if f" {joined} " in f" {phrase} " and head in ref:
            score = 1.0 if len(ref) > 1 else 0.95  # "coffee table" beats a bare "table"
        elif head == ref[-1]:
            score = 0.9 if len(ref) == 1 else 0.8
        elif head in ref:
            score = 0.7
        elif head and "".join(ref) in ("".join(words), head):  # "livingroom" vs "living room"
            score = 0.9
        else:
            ratio = difflib.SequenceMatcher(None, head, ref[-1]).ratio()
            score = 0.75 * ratio if ratio >= 0.8 else 0.0
        best = max(best, weight * score)
    if best:  # modifiers that the entity's names share break ties ("the side table")
        ref_words = {w for n in names for w in _words(n)}
        best += 0.01 * len(ref_words & (set(words) - {head}))
    return min(best, 1.0)


#: Household synonyms (both directions), used when a map's own references miss a word.
SYNONYMS: dict[str, tuple[str, ...]] = {}
for _group in (
    ("laptop", "computer", "pc", "notebook"),
    ("couch", "sofa"),
    ("mug", "cup"),
    ("tv", "television"),
    ("fridge", "refrigerator"),
    ("glasses", "spectacles", "eyeglasses"),
    ("phone", "cellphone", "mobile phone", "smartphone"),
    ("trash bin", "garbage can", "bin", "dustbin"),
    ("bathroom", "restroom", "toilet"),
    ("living room", "livingroom", "lounge"),
    ("bottle", "flask"),
    ("bookshelf", "shelf", "bookcase"),
):
    for _word in _group:
        SYNONYMS[_word] = tuple(w for w in _group if w != _word)


#: Kinds of household things a user asks for without naming one ("a drink", "something to eat",
#: "a fruit"), each with the words that name its members: a thing is of the kind when all the
#: words of one member are among its names ("tomato soup can" has "soup": food), and none of
#: :data:`NOT_OF_KIND`'s ("mustard bottle" is a bottle, not a drink). The coffee tin and the mug
#: are not drinks. The COCO classes a detector gives a real robot's map are among the members.
CATEGORIES: dict[str, tuple[str, ...]] = {
    "drink": ("water", "juice", "milk", "soda", "coke", "cola", "lemonade", "beer", "wine", "tea", "bottle"),
    "food": ("banana", "apple", "orange", "pear", "peach", "plum", "lemon", "strawberry", "cracker",
             "soup", "cereal", "cookie", "cookies", "biscuit", "bread", "sandwich", "chip", "pringle", "chocolate",
             "cake", "pizza", "donut", "hot dog", "carrot", "broccoli", "cheese", "meat", "tuna", "pudding"),
    "fruit": ("banana", "apple", "orange", "pear", "peach", "plum", "lemon", "strawberry", "grape"),
    "snack": ("banana", "apple", "cracker", "cookie", "cookies", "biscuit", "chip", "pringle", "chocolate",
              "donut", "cake", "pudding"),
    "reading": ("book", "magazine", "newspaper"),
}  # fmt: skip
#: Words that keep a thing out of a kind its other words put it in
NOT_OF_KIND: dict[str, tuple[str, ...]] = {
    "drink": (
        "mustard",
        "ketchup",
        "sauce",
        "oil",
        "vinegar",
        "soap",
        "shampoo",
        "bleach",
        "detergent",
        "medicine",
    ),
}
#: The words that name each kind, as the head of a phrase ("bring me a drink")
_CATEGORY_NOUNS = {
    "drink": "drink",
    "beverage": "drink",
    "refreshment": "drink",
    "food": "food",
    "meal": "food",
    "fruit": "fruit",
    "snack": "snack",
}
#: "something to drink", "anything I can eat", "something nice to read"
_SOMETHING_TO = re.compile(
    r"\b(?:something|anything)\s+(?:(?:nice|good|cold|else)\s+)?(?:to|i\s+can|i\s+could)\s+(drink|eat|read)\b"
)
_VERB_CATEGORY = {"drink": "drink", "eat": "food", "read": "reading"}


def something_to(text: str) -> str | None:
    """The phrase of `text` that asks for a kind of thing by what it is for ("could you bring me
    something to drink please": "something to drink"), or None."""
    m = _SOMETHING_TO.search(" ".join(text.lower().split()))
    return m.group(0) if m else None


def category_of(text: str) -> str | None:
    """The kind of thing a phrase asks for without naming one ("something to eat": food, "a
    cold drink": drink), or None where it names a thing ("the water bottle")."""
    said = " ".join(text.lower().split())
    m = _SOMETHING_TO.search(said)
    if m:
        return _VERB_CATEGORY[m.group(1)]
    head = phrase_head(said)
    return _CATEGORY_NOUNS.get(head) if head else None


def members_of(category: str, entities: Sequence[Entity]) -> list[Entity]:
    """The entities of a kind (see :data:`CATEGORIES`), in map order."""
    members = [set(_words(m)) for m in CATEGORIES[category]]
    excluded = {w for m in NOT_OF_KIND.get(category, ()) for w in _words(m)}
    out = []
    for entity in entities:
        words = {w for n in (*entity.names(), entity.type.replace("_", " ")) for w in _words(n)}
        if any(m <= words for m in members) and not words & excluded:
            out.append(entity)
    return out


#: "a glass of water", "a cup of tea": a container named for what it holds
_CONTAINER_OF = re.compile(
    r"^(?:(?:a|an|the|some|one|my|your)\s+)?(?:glass|cup|mug|bottle|can|box|bowl|plate|jar|pack|packet|bag"
    r"|carton|piece|slice|bit)\s+of\s+(.+)$"
)


def ground_element(
    element: str,
    text: str,
    entities: Sequence[Entity],
    *,
    head: str | None = None,
    threshold: float = 0.6,
    synonyms: dict[str, tuple[str, ...]] | None = None,
) -> Grounding:
    """Ground one element span on `entities`; `head` is its semantic head word if known.

    `synonyms` extends entity names (default: :data:`SYNONYMS`; pass {} for names only).
    """
    synonyms = SYNONYMS if synonyms is None else synonyms
    words = _words(text)
    content = [w for w in words if w not in _STOP]
    if element in NON_REFERENTIAL or not words:
        return Grounding(element, text, "not_a_reference")
    h = _singular(head.lower()) if head else (phrase_head(text) or (content[-1] if content else words[-1]))
    deictic = all(w in _DEICTIC or w in _STOP for w in words)
    floor = 0.9 if deictic else threshold  # "you"/"me" only by an entity literally named so
    scored = sorted(((_score(words, h, e, synonyms), e) for e in entities), key=lambda se: -se[0])
    scored = [(s, e) for s, e in scored if s >= floor]
    if deictic and not scored:
        if any(w in _PRONOUNS for w in words):
            return Grounding(element, text, "unresolved")  # anaphora: needs the dialogue context
        return Grounding(element, text, "not_a_reference")
    known = {
        w
        for e in entities
        for n in (*e.names(), e.type.lower())
        for m in (n, *synonyms.get(n, ()))
        for w in _words(m)
    }
    unknown = tuple(w for w in content if w not in known)
    weak = not scored or scored[0][0] < 0.9  # a name said outright wins over a kind
    category = (
        category_of(text) if weak and element not in ("Goal", "Source", "Location", "Area", "Path") else None
    )
    if category is not None:
        # "a drink": the things of that kind, not the sink its sound is close to; tied where several
        members = members_of(category, entities)
        if not members:
            return Grounding(element, text, "unresolved", category=category)
        if len(members) > 1:
            tied_members = tuple((e, 0.85) for e in members)
            return Grounding(
                element, text, "ambiguous", None, 0.85 / len(members), tied_members, category=category
            )
        return Grounding(
            element, text, "grounded", members[0], 0.85, ((members[0], 0.85),), category=category
        )
    contents = _CONTAINER_OF.match(" ".join(words)) if not scored else None
    if contents is not None:
        # "a glass of water" in a home with no glass: what it holds, as a weaker match (the water
        # bottle), the container's word still unknown so that the robot asks before bringing it
        held = ground_element(element, contents.group(1), entities, threshold=threshold, synonyms=synonyms)
        if held.status in ("grounded", "ambiguous"):
            weaker = tuple((e, 0.8 * c) for e, c in held.candidates)
            return replace(held, text=text, confidence=0.8 * held.confidence, candidates=weaker,
                           unknown_words=unknown or (h,))  # fmt: skip
    if not scored:
        return Grounding(element, text, "unresolved", unknown_words=unknown or (h,))
    top = scored[0][0]
    tied = [(e, s) for s, e in scored if s >= top - 1e-9]
    if len(tied) > 1:
        return Grounding(
            element, text, "ambiguous", None, top / len(tied), tuple(tied), unknown_words=unknown
        )
    return Grounding(
        element,
        text,
        "grounded",
        scored[0][1],
        top,
        tuple((e, s) for s, e in scored[:3]),
        unknown_words=unknown,
    )


def ground_frame(
    frame: CommandFrame,
    entities: Sequence[Entity],
    *,
    heads: dict[str, str] | None = None,
    threshold: float = 0.6,
) -> list[Grounding]:
    """Ground every element of a frame; `heads` maps element type -> semantic head word."""
    heads = heads or {}
    return [ground_element(k, v, entities, head=heads.get(k), threshold=threshold) for k, v in frame.items]


def ground_result(
    result: ParseResult, entities: Sequence[Entity], *, threshold: float = 0.6
) -> list[list[Grounding]]:
    """Ground every element of every frame of a parse, using the parser's semantic heads.

    One list per frame, in the order of ``result.frames``.
    """
    out = []
    for parsed in result.parsed:
        heads = {e.type: e.head for e in parsed.elements}
        out.append(ground_frame(parsed.to_command_frame(), entities, heads=heads, threshold=threshold))
    return out


def entities_from_huric(example: HuricExample) -> list[Entity]:
    """The semantic map of a HuRIC example as entities."""
    return [
        Entity(
            id=e.atom,
            type=e.type,
            lexical_references=e.lexical_references,
            position_m=(e.coordinate.x, e.coordinate.y, e.coordinate.z) if e.coordinate else None,
        )
        for e in example.entities
    ]


class StaticWorld:
    """A fixed list of entities as a WorldModel (tests, HuRIC maps, replay without perception)."""

    def __init__(self, entities: Iterable[Entity], people: dict[int, str] | None = None) -> None:
        self._entities = tuple(entities)
        self._people = dict(people or {})

    def entities(self) -> Sequence[Entity]:
        """All entities."""
        return self._entities

    def where_is(self, name: str) -> Entity | None:
        """The entity a name grounds to without ambiguity, or None."""
        g = ground_element("Theme", name, self._entities)
        return g.entity if g.status == "grounded" else None

    def who_is(self, track_id: int) -> str | None:
        """The identity given for a person track, or None."""
        return self._people.get(track_id)
