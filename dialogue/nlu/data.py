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
from typing import TYPE_CHECKING

from ..frames import FRAME_ELEMENTS, FRAME_NAMES, CommandFrame
from ..grounding import Entity, entities_from_huric
from ..huric import (
    Coordinate,
    Dependency,
    HuricCommand,
    HuricEntity,
    HuricExample,
    HuricFrame,
    HuricFrameElement,
    HuricToken,
    iter_hrc_files,
    read_hrc,
)

if TYPE_CHECKING:
    from .analysis import Token

__all__ = [
    "FRAMENET_EXEMPLARS_PATH",
    "SUPPLEMENT_PATH",
    "AnnotatedCommand",
    "AnnotatedElement",
    "AnnotatedFrame",
    "annotate",
    "from_huric",
    "from_json_object",
    "load_annotated",
    "read_json_list",
    "read_jsonl",
    "supplement_commands",
    "to_huric",
    "to_json_object",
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


def from_json_object(obj: object, where: str) -> AnnotatedCommand:
    """One ``{"text", "frames", "group"?}`` object (a JSONL line) as a command; `where` names it
    in the ValueError raised when it is malformed."""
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
        out.append(from_json_object(obj, where))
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
    return [from_json_object(obj, f"{path}[{i}]") for i, obj in enumerate(data)]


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


# --- commands the operator annotates (the console's dialogue log) ---------------------------

#: Words that evoke no frame of their own, skipped when a frame's lexical unit is looked for.
_NO_CONTENT = frozenset({"DET", "PRON", "PUNCT", "ADP", "CCONJ", "SCONJ", "INTJ", "PART", "SPACE"})
_NOT_EVOKING = frozenset(
    {"be", "do", "can", "could", "would", "will", "shall", "should", "may", "might", "must"}
)


def annotate(
    text: str,
    frames: Iterable[CommandFrame],
    *,
    group: str = "console",
    source: str = "",
    entities: Iterable[Entity] = (),
) -> AnnotatedCommand:
    """A gold command from a sentence and the frames an operator says it has (the CFR line of
    the dialogue log, corrected). Raises ValueError saying what is wrong: a frame or element
    name HuRIC does not have, or a span that is not words of the sentence.

    Each frame's lexical unit is the word of its `lexical_unit` lemma ("bring" finds
    "brought"), else the verb nearest before its first element that none of its elements
    holds; each span is its first whole-word occurrence after that word (else anywhere), as
    :func:`read_jsonl` locates them. A frame without elements and without a verb has no lexical
    unit (HuRIC allows an empty one). `frames` may be empty: "no command here" is a label too."""
    from .analysis import analyse

    clean = " ".join(str(text).split())
    if not clean:
        raise ValueError("the sentence is empty")
    frames = list(frames)
    tokens = analyse(clean)
    out = []
    for frame in frames:
        if frame.frame not in FRAME_NAMES:
            raise ValueError(f"unknown frame {frame.frame!r}{_did_you_mean(frame.frame, FRAME_NAMES)}; "
                             f"HuRIC's frames are {', '.join(FRAME_NAMES)}")  # fmt: skip
        located = []
        for etype, span in frame.items:
            if etype not in FRAME_ELEMENTS:
                raise ValueError(
                    f"{frame.frame}: unknown frame element {etype!r}{_did_you_mean(etype, FRAME_ELEMENTS)}"
                )
            start, end = _locate(clean, span)
            if start is None or end is None:
                raise ValueError(f'{frame.frame}.{etype}: "{span}" is not words of the sentence')
            located.append((etype, span, start))
        lu = _lexical_unit(tokens, frame, located)
        after = lu[0][1] if lu else 0
        elements = []
        for etype, span, _ in located:
            start, end = _locate(clean, span, after if span.lower() != "you" else 0)
            elements.append(AnnotatedElement(etype, clean[start:end], start, end))
        out.append(AnnotatedFrame(frame.frame, tuple(elements), lu))
    return AnnotatedCommand(clean, tuple(out), source=source, group=group, entities=tuple(entities))


def _did_you_mean(name: str, known: Iterable[str]) -> str:
    """' (did you mean Bringing?)' for a near miss ("Bringin", "Sough_entity"), else ''."""
    import difflib

    close = difflib.get_close_matches(name.lower(), [k.lower() for k in known], n=1, cutoff=0.75)
    by_lower = {k.lower(): k for k in known}
    return f" (did you mean {by_lower[close[0]]}?)" if close else ""


def _lexical_unit(
    tokens: list[Token], frame: CommandFrame, located: list[tuple[str, str, int]]
) -> tuple[tuple[int, int], ...]:
    """The character spans of the words that evoke `frame` (see :func:`annotate`): a verb and
    its particle ("pick ... up", "turn on"); () when none. `located`: the frame's elements as
    (type, span, start)."""
    inside = {i for _, span, start in located for i in range(start, start + len(span))}
    free = [t for t in tokens if t.idx not in inside]  # the words no element of the frame holds
    first = min((start for *_, start in located), default=None)
    t = _evoking_token(free, frame.lexical_unit, first)
    if t is None:
        return ()
    words = [t] + [p for p in free if p.head == t.i and p.dep == "prt"]
    return tuple((w.idx, w.idx + len(w.text)) for w in sorted(words, key=lambda w: w.i))


def _evoking_token(free: list[Token], lemma: str, first: int | None) -> Token | None:
    """Of the words no element holds, the one that evokes the frame: the word of its `lemma`,
    else a verb, else (a verb the tagger took for a noun: "veer to the left") a content word;
    the last such before the first element (at character `first`), else the first one."""
    candidates = [t for t in free if lemma in (t.lemma, t.lower)] if lemma else []
    if not candidates:
        candidates = [t for t in free if t.pos in ("VERB", "AUX") and t.lemma not in _NOT_EVOKING]
        candidates = candidates or [t for t in free if t.pos in ("VERB", "AUX")]
        candidates = candidates or [
            t for t in free if t.pos not in _NO_CONTENT and t.lower not in ("please", "robot")
        ]
    if not candidates:
        return None
    before = [t for t in candidates if first is not None and t.idx < first]
    return before[-1] if before else candidates[0]


def _semantic_head(tokens: list[Token], ids: tuple[int, ...]) -> int:
    """The 1-based id of a span's semantic head as HuRIC marks it: the span's syntactic head,
    and for a prepositional phrase its object ("kitchen" of "to the kitchen")."""
    inside = {i - 1 for i in ids}
    tops = [i for i in sorted(inside) if tokens[i].head == i or tokens[i].head not in inside]
    head = tops[0] if tops else max(inside)
    while tokens[head].pos == "ADP":
        objects = [t.i for t in tokens if t.i in inside and t.head == head and t.dep == "pobj"]
        if not objects:
            break
        head = objects[0]
    return head + 1


def to_json_object(command: AnnotatedCommand) -> dict[str, object]:
    """A command as one line of the JSONL format :func:`read_jsonl` reads (the lexical unit as
    its words of the sentence)."""
    frames = []
    for fr in command.frames:
        obj: dict[str, object] = {"frame": fr.name, "elements": {e.type: e.text for e in fr.elements}}
        if fr.lexical_unit:  # "turn on"; of "pick the mug up" the verb (JSONL has one phrase)
            whole = command.text[fr.lexical_unit[0][0] : fr.lexical_unit[-1][1]]
            words = " ".join(command.text[s:e] for s, e in fr.lexical_unit)
            obj["lexical_unit"] = whole if whole == words else words.split()[0]
        frames.append(obj)
    out: dict[str, object] = {"text": command.text, "frames": frames}
    if command.group:
        out["group"] = command.group
    return out


def to_huric(command: AnnotatedCommand, example_id: str) -> HuricExample:
    """A command as a HuRIC example: spaCy's tokens (Penn tags, lemmas) and dependencies, each
    frame element's tokens with its syntactic head as the semantic head, the lexical unit's
    tokens, and the map the command was given in. Spans without offsets cannot be written:
    ValueError."""
    from .analysis import analyse

    tokens = analyse(command.text)
    huric_tokens = tuple(HuricToken(t.i + 1, t.text, t.lemma, t.tag) for t in tokens)
    deps = tuple(
        Dependency(0 if t.head == t.i else t.head + 1, t.i + 1, "root" if t.head == t.i else t.dep.lower())
        for t in tokens
    )

    def ids_of(start: int, end: int) -> tuple[int, ...]:
        return tuple(t.i + 1 for t in tokens if t.idx < end and t.idx + len(t.text) > start)

    frames = []
    for fr in command.frames:
        elements = []
        for e in fr.elements:
            if e.start is None or e.end is None:
                raise ValueError(f'{fr.name}.{e.type}: "{e.text}" has no place in the sentence')
            ids = ids_of(e.start, e.end)
            elements.append(HuricFrameElement(e.type, ids, _semantic_head(tokens, ids)))
        lu = tuple(i for s, e in fr.lexical_unit for i in ids_of(s, e))
        frames.append(HuricFrame(fr.name, lu, tuple(elements)))
    entities = tuple(
        HuricEntity(
            atom=e.id,
            type=e.type,
            lexical_references=e.lexical_references,
            coordinate=Coordinate(*e.position_m, 0.0) if e.position_m is not None else None,
        )
        for e in command.entities
    )
    cmd = HuricCommand(command.text, huric_tokens, deps, tuple(frames))
    return HuricExample(example_id, None, (cmd,), entities, ())
