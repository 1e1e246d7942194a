"""Annotated commands for training and evaluation, read from HuRIC or from JSONL.

HuRIC gives exact token spans (mapped to character offsets), lexical units and semantic
heads. A JSONL file gives one ``{"text": ..., "frames": [{"frame", "elements"}]}`` object per
line (optionally ``"lexical_unit": "bring"`` per frame); its spans are located in the text by
search, which is enough to train and to score.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from ..frames import CommandFrame
from ..grounding import Entity, entities_from_huric
from ..huric import HuricExample, iter_hrc_files, read_hrc

__all__ = [
    "FRAMENET_EXEMPLARS_PATH",
    "SUPPLEMENT_PATH",
    "AnnotatedCommand",
    "AnnotatedElement",
    "AnnotatedFrame",
    "from_huric",
    "load_annotated",
    "read_json_list",
    "read_jsonl",
    "supplement_commands",
]


@dataclass(frozen=True)
class AnnotatedElement:
    """A gold frame element: type, span text, character offsets (None if unknown), head word
    and the head's character offset (`head_start`)."""

    type: str
    text: str
    start: int | None = None
    end: int | None = None
    head: str | None = None
    head_start: int | None = None


@dataclass(frozen=True)
class AnnotatedFrame:
    """A gold frame: name, lexical-unit character spans (may be empty) and elements."""

    name: str
    elements: tuple[AnnotatedElement, ...]
    lexical_unit: tuple[tuple[int, int], ...] = ()

    def to_command_frame(self) -> CommandFrame:
        """The frame as the parser would report it."""
        return CommandFrame(self.name, [(e.type, e.text) for e in self.elements])


@dataclass(frozen=True)
class AnnotatedCommand:
    """A gold command: text, frames, where it came from (`source`), its subcorpus (`group`) and
    the semantic map it was given in (`entities`; HuRIC has one per command, JSONL none)."""

    text: str
    frames: tuple[AnnotatedFrame, ...]
    source: str = ""
    group: str = ""
    entities: tuple[Entity, ...] = ()

    def command_frames(self) -> list[CommandFrame]:
        """The gold frames as CommandFrames."""
        return [f.to_command_frame() for f in self.frames]


def from_huric(example: HuricExample) -> AnnotatedCommand:
    """The first command of a HuRIC example with character offsets and semantic heads."""
    cmd = example.command
    frames = []
    for fr in cmd.frames:
        elements = []
        for fe in fr.elements:
            start, end = cmd.char_span(fe.token_ids)
            # a few corpus heads point outside their element: treat them as unknown
            ok = fe.semantic_head in fe.token_ids
            head = cmd.token(fe.semantic_head).surface if ok and fe.semantic_head else None
            head_start = cmd.char_span((fe.semantic_head,))[0] if ok and fe.semantic_head else None
            elements.append(AnnotatedElement(fe.type, cmd.sentence[start:end], start, end, head, head_start))
        lu = _runs(fr.lexical_unit)
        frames.append(AnnotatedFrame(fr.name, tuple(elements), tuple(cmd.char_span(run) for run in lu)))
    return AnnotatedCommand(
        cmd.sentence,
        tuple(frames),
        source=str(example.path or example.id),
        group=example.subcorpus,
        entities=tuple(entities_from_huric(example)),
    )


def _runs(ids: tuple[int, ...]) -> list[tuple[int, ...]]:
    runs: list[list[int]] = []
    for i in sorted(ids):
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return [tuple(r) for r in runs]


def _locate(text: str, span: str, after: int = 0) -> tuple[int | None, int | None]:
    """Where `span` occurs in `text` as whole words (so "is" is not found inside "this"), at or
    after character `after` if it occurs there, else anywhere; (None, None) if nowhere."""
    low, target = text.lower(), span.lower().strip()
    if not target:
        return None, None
    pattern = re.compile(r"(?<!\w)" + re.escape(target) + r"(?!\w)")
    found = pattern.search(low, after) or pattern.search(low)
    return (found.start(), found.end()) if found else (None, None)


def _from_json(obj: object, where: str) -> AnnotatedCommand:
    if not isinstance(obj, dict) or not isinstance(obj.get("text"), str):
        raise ValueError(f"{where}: expected an object with a 'text' string")
    text: str = obj["text"]
    frames = []
    for fd in obj.get("frames") or []:
        frame = CommandFrame.from_dict(fd)
        lu: tuple[tuple[int, int], ...] = ()
        lu_text = fd.get("lexical_unit") if isinstance(fd, dict) else None
        if isinstance(lu_text, str):
            s, e = _locate(text, lu_text)
            if s is not None and e is not None:
                lu = ((s, e),)
        after = lu[0][1] if lu else 0
        elements = []
        for etype, span in frame.items:
            s, e = _locate(text, span, after if span.lower() != "you" else 0)
            elements.append(AnnotatedElement(etype, span, s, e, None))
        frames.append(AnnotatedFrame(frame.frame, tuple(elements), lu))
    group = obj.get("group")
    return AnnotatedCommand(text, tuple(frames), source=where, group=group if isinstance(group, str) else "")


def read_jsonl(path: str | Path) -> list[AnnotatedCommand]:
    """Commands from a JSONL file; raises ValueError naming the file and line when malformed."""
    path = Path(path)
    out = []
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        where = f"{path}:{n}"
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as err:
            raise ValueError(f"{where}: not JSON: {err}") from None
        out.append(_from_json(obj, where))
    return out


def read_json_list(path: str | Path) -> list[AnnotatedCommand]:
    """Commands from a JSON file holding a list of the JSONL objects."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"{path}: cannot read JSON: {err}") from None
    if not isinstance(data, list):
        raise ValueError(f"{path}: expected a JSON list of commands")
    return [_from_json(obj, f"{path}[{i}]") for i, obj in enumerate(data)]


#: Hand-written commands for the frames HuRIC has (almost) no examples of (Manipulation,
#: Perception_active, Attaching, Giving, Releasing, ...) and for questions ("where is ...").
#: Written for this project following HuRIC's span conventions; none is a HuRIC sentence.
SUPPLEMENT_PATH = Path(__file__).parent / "supplement" / "supplement_en.json"
#: Hand-written exemplars of frame elements that FrameNet defines for the 18 frames but that most
#: HuRIC subcorpora seldom or never annotate: the addressee "you" as the frame's agent-like
#: element (Agent, Theme of a motion, Perceiver, Donor, Inspector), Manner and Speed adverbs,
#: Path, Direction and Source of motions, Closure's Container_portal and Degree, noun phrases
#: that keep their own prepositional phrase ("the woman with the green umbrella"), and clauses that
#: are no command (a speaker's wish: "i want to cook dinner"; the "go" of "go grab the towel").
#: FrameNet's conventions, in this project's vocabulary; none is a HuRIC sentence.
FRAMENET_EXEMPLARS_PATH = Path(__file__).parent / "supplement" / "framenet_en.json"


def supplement_commands() -> list[AnnotatedCommand]:
    """The packaged supplementary training commands (added to training, never to test sets):
    those of SUPPLEMENT_PATH, then the frame-element exemplars of FRAMENET_EXEMPLARS_PATH."""
    return read_json_list(SUPPLEMENT_PATH) + read_json_list(FRAMENET_EXEMPLARS_PATH)


def load_annotated(paths: Iterable[str | Path]) -> list[AnnotatedCommand]:
    """Commands from HuRIC directories or `.hrc` files (recursively), `.jsonl` and `.json` files."""
    out: list[AnnotatedCommand] = []
    for p in paths:
        p = Path(p)
        if p.is_file() and p.suffix == ".jsonl":
            out.extend(read_jsonl(p))
        elif p.is_file() and p.suffix == ".json":
            out.extend(read_json_list(p))
        else:
            out.extend(from_huric(read_hrc(f)) for f in iter_hrc_files(p))
    return out
