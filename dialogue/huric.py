"""Reader of the HuRIC corpus format (`.hrc` XML, HuRIC 2.x).

One file holds one example: a command (sentence, tokens with lemma and POS, dependencies,
frames with lexical units and frame elements), the semantic map of the house the command was
given in (entities with type, lexical references and coordinates) and the lexical groundings
that link tokens to map entities. Frame elements list their tokens directly::

    <frameElement type="Theme" semanticHead="4"><token id="3"/><token id="4"/></frameElement>

Token ids are 1-based; dependency heads use 0 for the root. Everything here is a frozen
dataclass; malformed files raise :class:`HuricFormatError` naming the file.
:func:`format_hrc` writes an example back in the same layout (``parse_hrc(format_hrc(x))``
gives `x` again), for commands the operator annotates in the console.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "Coordinate",
    "Dependency",
    "HuricCommand",
    "HuricEntity",
    "HuricExample",
    "HuricFormatError",
    "HuricFrame",
    "HuricFrameElement",
    "HuricToken",
    "LexicalGrounding",
    "format_hrc",
    "iter_hrc_files",
    "read_corpus",
    "read_hrc",
]


class HuricFormatError(ValueError):
    """A `.hrc` file is not well-formed XML or misses required HuRIC structure."""


@dataclass(frozen=True)
class HuricToken:
    """One corpus token; `id` is 1-based as in the file."""

    id: int
    surface: str
    lemma: str
    pos: str


@dataclass(frozen=True)
class Dependency:
    """A typed dependency arc; `head` is 0 for the root."""

    head: int
    dependent: int
    type: str


@dataclass(frozen=True)
class HuricFrameElement:
    """A frame element: its type (e.g. "Theme"), token ids (sorted) and semantic head token id.

    The head is kept as the file gives it; in a few HuRIC files it lies outside the element.
    """

    type: str
    token_ids: tuple[int, ...]
    semantic_head: int | None


@dataclass(frozen=True)
class HuricFrame:
    """A frame instance: its name, the lexical-unit token ids and its frame elements."""

    name: str
    lexical_unit: tuple[int, ...]
    elements: tuple[HuricFrameElement, ...]


@dataclass(frozen=True)
class HuricCommand:
    """One command: the sentence, its tokens and dependencies, and its frames."""

    sentence: str
    tokens: tuple[HuricToken, ...]
    dependencies: tuple[Dependency, ...]
    frames: tuple[HuricFrame, ...]

    def token(self, token_id: int) -> HuricToken:
        """The token with this 1-based id."""
        return self.tokens[token_id - 1]

    def text_of(self, token_ids: tuple[int, ...]) -> str:
        """The surface text of these tokens, joined by single spaces (as the sentence is)."""
        return " ".join(self.token(i).surface for i in token_ids)

    def char_span(self, token_ids: tuple[int, ...]) -> tuple[int, int]:
        """Character offsets [start, end) of a contiguous token range in `sentence`."""
        starts = self._char_starts()
        first, last = min(token_ids), max(token_ids)
        return starts[first - 1], starts[last - 1] + len(self.token(last).surface)

    def _char_starts(self) -> list[int]:
        starts, pos = [], 0
        for tok in self.tokens:
            found = self.sentence.find(tok.surface, pos)
            start = found if found >= 0 else pos
            starts.append(start)
            pos = start + len(tok.surface)
        return starts


@dataclass(frozen=True)
class Coordinate:
    """An entity's position in the map's frame (units as in the corpus) and heading `angle`."""

    x: float
    y: float
    z: float
    angle: float


@dataclass(frozen=True)
class HuricEntity:
    """A semantic-map entity: atom id, type (class), lexical references, attributes, position."""

    atom: str
    type: str
    lexical_references: tuple[str, ...]
    coordinate: Coordinate | None
    attributes: tuple[tuple[str, tuple[str, ...]], ...] = ()

    def attribute(self, name: str) -> tuple[str, ...]:
        """The values of one attribute (empty when absent)."""
        for key, values in self.attributes:
            if key == name:
                return values
        return ()


@dataclass(frozen=True)
class LexicalGrounding:
    """The corpus's gold link from a token (1-based id) to an entity atom."""

    atom: str
    token_id: int


@dataclass(frozen=True)
class HuricExample:
    """One `.hrc` file: id, commands, the semantic map and lexical groundings."""

    id: str
    path: Path | None
    commands: tuple[HuricCommand, ...]
    entities: tuple[HuricEntity, ...]
    groundings: tuple[LexicalGrounding, ...]

    @property
    def command(self) -> HuricCommand:
        """The (first) command; every file of HuRIC 2.1 holds exactly one."""
        return self.commands[0]

    @property
    def subcorpus(self) -> str:
        """The name of the folder the file lies in (e.g. "Rockin1"), or "" if unknown."""
        return self.path.parent.name if self.path is not None else ""


def _int(value: str | None, what: str, where: str) -> int:
    if value is None:
        raise HuricFormatError(f"{where}: missing {what}")
    try:
        return int(value)
    except ValueError:
        raise HuricFormatError(f"{where}: {what} is not an integer: {value!r}") from None


def _float(value: str | None) -> float:
    try:
        return float(value) if value is not None else 0.0
    except ValueError:
        return float("nan")


def _token_ids(elem: ET.Element, where: str) -> tuple[int, ...]:
    return tuple(sorted(_int(t.get("id"), "token id", where) for t in elem.findall("token")))


def _parse_command(elem: ET.Element, where: str) -> HuricCommand:
    sentence = (elem.findtext("sentence") or "").strip()
    tokens = []
    for t in elem.findall("tokens/token"):
        surface = t.get("surface")
        if surface is None:
            raise HuricFormatError(f"{where}: token without surface")
        tokens.append(
            HuricToken(
                id=_int(t.get("id"), "token id", where),
                surface=surface,
                lemma=t.get("lemma") or surface.lower(),
                pos=t.get("pos") or "",
            )
        )
    if not tokens:
        raise HuricFormatError(f"{where}: command has no tokens")
    if [t.id for t in tokens] != list(range(1, len(tokens) + 1)):
        raise HuricFormatError(f"{where}: token ids are not 1..{len(tokens)} in order")
    if not sentence:
        sentence = " ".join(t.surface for t in tokens)
    deps = tuple(
        Dependency(
            head=_int(d.get("from"), "dep from", where),
            dependent=_int(d.get("to"), "dep to", where),
            type=d.get("type") or "",
        )
        for d in elem.findall("dependencies/dep")
    )
    frames = []
    for f in elem.findall("semantics/frames/frame"):
        name = f.get("name")
        if not name:
            raise HuricFormatError(f"{where}: frame without name")
        elements = []
        for fe in f.findall("frameElements/frameElement"):
            fe_type = fe.get("type")
            ids = _token_ids(fe, where)
            if not fe_type or not ids:
                raise HuricFormatError(f"{where}: frame element of {name} without type or tokens")
            head = fe.get("semanticHead")
            elements.append(
                HuricFrameElement(
                    type=fe_type,
                    token_ids=ids,
                    semantic_head=_int(head, "semanticHead", where) if head else None,
                )
            )
        lu_elem = f.find("lexicalUnit")
        lexical_unit = _token_ids(lu_elem, where) if lu_elem is not None else ()
        frames.append(HuricFrame(name=name, lexical_unit=lexical_unit, elements=tuple(elements)))
    n = len(tokens)
    for fr in frames:
        used = list(fr.lexical_unit) + [i for e in fr.elements for i in e.token_ids]
        if any(not 1 <= i <= n for i in used):
            raise HuricFormatError(f"{where}: frame {fr.name} refers to a token outside 1..{n}")
    return HuricCommand(sentence=sentence, tokens=tuple(tokens), dependencies=deps, frames=tuple(frames))


def _parse_entity(elem: ET.Element, where: str) -> HuricEntity:
    atom = elem.get("atom")
    if not atom:
        raise HuricFormatError(f"{where}: entity without atom")
    attributes = []
    lexical: tuple[str, ...] = ()
    for a in elem.findall("attributes/attribute"):
        values = tuple((v.text or "").strip() for v in a.findall("value"))
        name = a.get("name") or ""
        if name == "lexical_references":
            lexical = tuple(v for v in values if v)
        else:
            attributes.append((name, values))
    c = elem.find("coordinate")
    coordinate = (
        Coordinate(
            x=_float(c.get("x")), y=_float(c.get("y")), z=_float(c.get("z")), angle=_float(c.get("angle"))
        )
        if c is not None
        else None
    )
    return HuricEntity(
        atom=atom,
        type=elem.get("type") or "",
        lexical_references=lexical,
        coordinate=coordinate,
        attributes=tuple(attributes),
    )


def parse_hrc(text: str | bytes, *, name: str = "<string>", path: Path | None = None) -> HuricExample:
    """Parse the XML text of one `.hrc` example; `name` is used in error messages."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise HuricFormatError(f"{name}: malformed XML: {err}") from None
    if root.tag != "huricExample":
        raise HuricFormatError(f"{name}: root element is <{root.tag}>, expected <huricExample>")
    commands = tuple(_parse_command(c, name) for c in root.findall("commands/command"))
    if not commands:
        raise HuricFormatError(f"{name}: no <command>")
    entities = tuple(_parse_entity(e, name) for e in root.findall("semanticMap/entities/entity"))
    groundings = tuple(
        LexicalGrounding(atom=g.get("atom") or "", token_id=_int(g.get("tokenId"), "tokenId", name))
        for g in root.findall("lexicalGroundings/lexicalGrounding")
    )
    return HuricExample(
        id=root.get("id") or (path.stem if path else ""),
        path=path,
        commands=commands,
        entities=entities,
        groundings=groundings,
    )


def read_hrc(path: str | Path) -> HuricExample:
    """Read one `.hrc` file; raises HuricFormatError (naming the file) when it is malformed."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise HuricFormatError(f"{path}: cannot read: {err}") from None
    return parse_hrc(data, name=str(path), path=path)


def iter_hrc_files(*roots: str | Path) -> Iterator[Path]:
    """All `.hrc` files under the given files or directories (recursively), sorted per root."""
    for root in roots:
        root = Path(root)
        if root.is_file():
            yield root
        elif root.is_dir():
            yield from sorted(root.rglob("*.hrc"))
        else:
            raise FileNotFoundError(f"no such HuRIC file or directory: {root}")


def read_corpus(*roots: str | Path) -> list[HuricExample]:
    """Read every `.hrc` file under the given directories (recursively), in a stable order."""
    return [read_hrc(p) for p in iter_hrc_files(*roots)]


def _number(value: float) -> str:
    return repr(float(value))


def _token_list(parent: ET.Element, tag: str, token_ids: tuple[int, ...], **attrs: str) -> ET.Element:
    elem = ET.SubElement(parent, tag, attrs)
    for i in token_ids:
        ET.SubElement(elem, "token", {"id": str(i)})
    return elem


def _command_xml(parent: ET.Element, cmd: HuricCommand) -> None:
    elem = ET.SubElement(parent, "command")
    ET.SubElement(elem, "sentence").text = cmd.sentence
    tokens = ET.SubElement(elem, "tokens")
    for t in cmd.tokens:
        ET.SubElement(
            tokens, "token", {"id": str(t.id), "lemma": t.lemma, "pos": t.pos, "surface": t.surface}
        )
    deps = ET.SubElement(elem, "dependencies")
    for d in cmd.dependencies:
        ET.SubElement(deps, "dep", {"from": str(d.head), "to": str(d.dependent), "type": d.type})
    frames = ET.SubElement(ET.SubElement(elem, "semantics"), "frames")
    for fr in cmd.frames:
        frame = ET.SubElement(frames, "frame", {"name": fr.name})
        _token_list(frame, "lexicalUnit", fr.lexical_unit)
        elements = ET.SubElement(frame, "frameElements")
        for fe in fr.elements:
            head = {"semanticHead": str(fe.semantic_head)} if fe.semantic_head is not None else {}
            _token_list(elements, "frameElement", fe.token_ids, type=fe.type, **head)


def _entity_xml(parent: ET.Element, entity: HuricEntity) -> None:
    elem = ET.SubElement(parent, "entity", {"atom": entity.atom, "type": entity.type})
    attributes = ET.SubElement(elem, "attributes")
    for name, values in (*entity.attributes, ("lexical_references", entity.lexical_references)):
        attribute = ET.SubElement(attributes, "attribute", {"name": name})
        for value in values:
            ET.SubElement(attribute, "value").text = value
    c = entity.coordinate
    if c is not None:
        ET.SubElement(
            elem,
            "coordinate",
            {"angle": _number(c.angle), "x": _number(c.x), "y": _number(c.y), "z": _number(c.z)},
        )


def format_hrc(example: HuricExample) -> str:
    """The `.hrc` XML text of an example, in the corpus's own layout (UTF-8 declaration, two-space
    indent); :func:`parse_hrc` reads it back to an equal example (`path` aside)."""
    root = ET.Element("huricExample", {"id": example.id})
    commands = ET.SubElement(root, "commands")
    for cmd in example.commands:
        _command_xml(commands, cmd)
    entities = ET.SubElement(ET.SubElement(root, "semanticMap"), "entities")
    for entity in example.entities:
        _entity_xml(entities, entity)
    groundings = ET.SubElement(root, "lexicalGroundings")
    for g in example.groundings:
        ET.SubElement(groundings, "lexicalGrounding", {"atom": g.atom, "tokenId": str(g.token_id)})
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
