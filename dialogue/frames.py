"""Command frames (HuRIC / FrameNet style) and the RoCKIn@Home FBM3 CFR line format.

A :class:`CommandFrame` is a frame name ("Bringing") and its frame elements in sentence order
(("Beneficiary", "me"), ("Theme", "a glass of water")). The CFR line of a command writes each
frame as ``BRINGING(beneficiary:"me",theme:"a glass of water")`` (frame upper case, element
names lower case, spans in double quotes) and joins several frames with ``#``::

    MOTION(goal:"to the kitchen")#BRINGING(beneficiary:"me",theme:"a glass of water")
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

__all__ = [
    "FRAME_ELEMENTS",
    "FRAME_NAMES",
    "CfrSyntaxError",
    "CommandFrame",
    "format_cfr",
    "frames_from_json",
    "parse_cfr",
]

#: The 18 English HuRIC frames, most frequent first.
FRAME_NAMES: tuple[str, ...] = (
    "Bringing",
    "Motion",
    "Locating",
    "Taking",
    "Placing",
    "Change_operational_state",
    "Cotheme",
    "Being_located",
    "Inspecting",
    "Closure",
    "Arriving",
    "Attaching",
    "Being_in_category",
    "Giving",
    "Change_direction",
    "Releasing",
    "Perception_active",
    "Manipulation",
)

#: Frame element names used in HuRIC (FrameNet names, capitalised, underscores for spaces).
FRAME_ELEMENTS: tuple[str, ...] = (
    "Agent",
    "Angle",
    "Area",
    "Beneficiary",
    "Category",
    "Cognizer",
    "Container_portal",
    "Containing_object",
    "Cotheme",
    "Degree",
    "Desired_state",
    "Device",
    "Direction",
    "Distance",
    "Donor",
    "Entity",
    "Goal",
    "Ground",
    "Inspector",
    "Item",
    "Location",
    "Manner",
    "Operational_state",
    "Path",
    "Perceiver",
    "Phenomenon",
    "Place",
    "Reason",
    "Recipient",
    "Sought_entity",
    "Source",
    "Speed",
    "Theme",
    "Unwanted_entity",
)

_CANONICAL_FRAME = {name.upper(): name for name in FRAME_NAMES}
_CANONICAL_ELEMENT = {name.lower(): name for name in FRAME_ELEMENTS}


def _canonical_frame(name: str) -> str:
    key = name.strip().upper()
    return _CANONICAL_FRAME.get(key, key[:1] + key[1:].lower())


def _canonical_element(name: str) -> str:
    key = name.strip().lower()
    return _CANONICAL_ELEMENT.get(key, key[:1].upper() + key[1:])


@dataclass(frozen=True)
class CommandFrame:
    """One understood frame: its name and (element type, span text) pairs in sentence order.

    Build it with a mapping or with pairs: ``CommandFrame("Bringing", {"Theme": "the mug"})``.
    Element names are one per frame (a repeated name keeps its first span).

    `lexical_unit` is the lemma of the words that evoked the frame ("open", "turn"), where the
    parser knows it: the robot's replies use it ("I will open the fridge", not "open or
    close"). It is not part of a frame's identity (equality, CFR, JSON), which HuRIC defines by
    the frame and its elements.

    `mood` is "statement" where the user told the robot something rather than asked or
    commanded it ("there is a cup on the table", "this is the kitchen"): the dialogue manager
    sets it, and it is not part of a frame's identity either.
    """

    frame: str
    items: tuple[tuple[str, str], ...] = ()
    lexical_unit: str = field(default="", compare=False, hash=False)
    mood: str = field(default="", compare=False, hash=False)
    _map: Mapping[str, str] = field(init=False, repr=False, compare=False, hash=False)

    def __init__(
        self,
        frame: str,
        elements: Mapping[str, str] | Iterable[tuple[str, str]] = (),
        *,
        lexical_unit: str = "",
        mood: str = "",
    ) -> None:
        pairs = tuple(elements.items()) if isinstance(elements, Mapping) else tuple(elements)
        seen: dict[str, str] = {}
        for key, value in pairs:
            seen.setdefault(str(key), str(value))
        object.__setattr__(self, "frame", str(frame))
        object.__setattr__(self, "items", tuple(seen.items()))
        object.__setattr__(self, "lexical_unit", str(lexical_unit).strip().lower())
        object.__setattr__(self, "mood", str(mood))
        object.__setattr__(self, "_map", MappingProxyType(seen))

    def with_elements(self, elements: Mapping[str, str] | Iterable[tuple[str, str]]) -> CommandFrame:
        """The same frame (name, lexical unit, mood) with other elements."""
        return CommandFrame(self.frame, elements, lexical_unit=self.lexical_unit, mood=self.mood)

    def with_mood(self, mood: str) -> CommandFrame:
        """The same frame, said in another mood ("statement")."""
        return CommandFrame(self.frame, self.items, lexical_unit=self.lexical_unit, mood=mood)

    @property
    def elements(self) -> Mapping[str, str]:
        """Element type -> span text (read-only, in sentence order)."""
        return self._map

    def get(self, element: str, default: str | None = None) -> str | None:
        """The span of one element (e.g. "Theme"), or `default`."""
        return self._map.get(element, default)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form: ``{"frame": "Bringing", "elements": {"Theme": "the mug"}}``."""
        return {"frame": self.frame, "elements": dict(self.items)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CommandFrame:
        """Inverse of :meth:`to_dict`; raises ValueError on a malformed object."""
        if not isinstance(data, Mapping) or not isinstance(data.get("frame"), str):
            raise ValueError(f"not a frame object: {data!r}")
        elements = data.get("elements") or {}
        if not isinstance(elements, Mapping):
            raise ValueError(f"frame elements must be an object: {elements!r}")
        return cls(data["frame"], {str(k): str(v) for k, v in elements.items()})

    def to_cfr(self) -> str:
        """This frame as one CFR term: ``BRINGING(theme:"the mug",beneficiary:"me")``."""
        args = ",".join(f'{k.lower()}:"{_escape(v)}"' for k, v in self.items)
        return f"{self.frame.upper()}({args})"


def _escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def format_cfr(frames: Iterable[CommandFrame]) -> str:
    """The CFR line of a command: its frames' terms joined by ``#`` ("" when there are none)."""
    return "#".join(f.to_cfr() for f in frames)


class CfrSyntaxError(ValueError):
    """A CFR line does not follow ``FRAME(element:"span",...)#...``."""


_FRAME_RE = re.compile(r"\s*([A-Za-z][A-Za-z_]*)\s*\(")
_ARG_RE = re.compile(r'\s*([A-Za-z][A-Za-z_]*)\s*:\s*"((?:[^"\\]|\\.)*)"\s*')
_SEP_RE = re.compile(r"\s*[#;]?\s*")


def parse_cfr(line: str) -> list[CommandFrame]:
    """Parse a CFR line back into frames (names restored to HuRIC case: ``Bringing``, ``Theme``).

    Frames may be separated by ``#``, ``;`` or whitespace. Raises CfrSyntaxError.
    """
    frames: list[CommandFrame] = []
    pos, n = 0, len(line)
    while True:
        sep = _SEP_RE.match(line, pos)
        pos = sep.end() if sep else pos
        if pos >= n:
            break
        m = _FRAME_RE.match(line, pos)
        if not m:
            raise CfrSyntaxError(f"expected FRAME( at column {pos}: {line!r}")
        name, pos = m.group(1), m.end()
        items: list[tuple[str, str]] = []
        while True:
            if line.startswith(")", pos):
                pos += 1
                break
            a = _ARG_RE.match(line, pos)
            if not a:
                raise CfrSyntaxError(f'expected element:"span" at column {pos}: {line!r}')
            value = re.sub(r"\\(.)", r"\1", a.group(2))
            items.append((_canonical_element(a.group(1)), value))
            pos = a.end()
            if line.startswith(",", pos):
                pos += 1
            elif not line.startswith(")", pos):
                raise CfrSyntaxError(f"expected , or ) at column {pos}: {line!r}")
        frames.append(CommandFrame(_canonical_frame(name), items))
    return frames


def frames_from_json(data: Iterable[Mapping[str, Any]]) -> list[CommandFrame]:
    """Frames from a JSON list of ``{"frame", "elements"}`` objects."""
    return [CommandFrame.from_dict(d) for d in data]
