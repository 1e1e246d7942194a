"""The frame parser: text -> HuRIC command frames, with two CRFs over spaCy analyses.

>>> parser = FrameParser.load()                       # the model shipped in the package
>>> parser.parse("go to the kitchen and bring me a glass of water").cfr
'MOTION(goal:"to the kitchen")#BRINGING(beneficiary:"me",theme:"a glass of water")'

Bad input (empty, huge, binary noise, foreign words, unknown verbs) gives an empty result
with a `reason`, never an exception. Input longer than MAX_CHARS is cut at a word boundary and
the result says so.
"""

from __future__ import annotations

import contextvars
import json
import math
import threading
import unicodedata
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..frames import CommandFrame, format_cfr

if TYPE_CHECKING:
    from ..grounding import Entity
from .analysis import Token, analyse, analyse_cached, semantic_head, span_text
from .features import (
    SentenceView,
    argument_features,
    map_points,
    map_relation,
    predicate_features,
    spatial_relations,
)
from .lexicon import FRAME_LEXICON
from .training import ARGUMENTS_FILE, META_FILE, PREDICATES_FILE, predicate_head

__all__ = [
    "DEFAULT_MODEL_DIR",
    "MAX_CHARS",
    "DecodingOptions",
    "FrameParser",
    "ParseResult",
    "ParsedElement",
    "ParsedFrame",
]

DEFAULT_MODEL_DIR = Path(__file__).parent / "models" / "huric_en"
#: Longest input parsed; longer text is cut (a spoken command is rarely over 200 characters).
MAX_CHARS = 500
NO_COMMAND = "no command understood"
#: Other frames the CRF gives at least this probability at a lexical unit are decoded too; the
#: frame whose elements fit it best (see FrameParser._signature_p) wins.
CANDIDATE_MARGINAL = 0.05

#: A particle of the frame's verb that the argument CRF tagged inside an element is given the
#: element the CRF gives the most probability to start there when that reaches this (see
#: FrameParser._free_particles); else no element.
PARTICLE_MARGINAL = 0.2


@dataclass(frozen=True, kw_only=True)
class DecodingOptions:
    """Parse-time choices, kept in the model's ``model.json`` ("decoding") where training chose
    them by cross-validation (``hri nlu train --tune``); these defaults otherwise.

    - `candidate_marginal`: other frames of the lexical unit decoded when the CRF gives them at
      least this probability;
    - `signature_weight`: weight of log P(element types | frame) against the CRF's log marginal
      when choosing among those frames;
    - `cut_loose_ends`: cut an element span where it runs into a separate adverbial or
      coordinated phrase of the verb ("me | slowly", "to the kitchen | and then in the bathroom",
      "quickly | to the corner"): a later root of the span, in the dependency tree, that is a
      cc / conj / advmod / npadvmod of something outside the span;
    - `verb_marginal`: a verb the CRF left outside every lexical unit is still decoded as one when
      it may evoke a frame (in training or in the verb lexicon) and the CRF gives that frame at
      least this probability there: run-on speech without punctuation ("i lost my keys find them
      please"), where the tagger's best sequence can miss the verb of the command. 0 turns it
      off;
    - `map_weight`: with a semantic map, weight of log P(where the map puts the clause's place
      phrases | frame) (see features.map_relation; counted in training) when choosing among a
      lexical unit's frames: a Taking leaves its object where it is, so a place phrase far from
      the object ("take the box on the table on the couch") points to Bringing. 0 turns it off."""

    candidate_marginal: float = CANDIDATE_MARGINAL
    signature_weight: float = 1.0
    cut_loose_ends: bool = False
    verb_marginal: float = 0.0
    map_weight: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return {
            "candidate_marginal": self.candidate_marginal,
            "signature_weight": self.signature_weight,
            "cut_loose_ends": self.cut_loose_ends,
            "verb_marginal": self.verb_marginal,
            "map_weight": self.map_weight,
        }

    @classmethod
    def from_dict(cls, data: object) -> DecodingOptions:
        """From :meth:`to_dict` output (missing or malformed fields: defaults)."""
        if not isinstance(data, dict):
            return cls()
        d = cls()
        return cls(
            candidate_marginal=float(data.get("candidate_marginal", d.candidate_marginal)),
            signature_weight=float(data.get("signature_weight", d.signature_weight)),
            cut_loose_ends=bool(data.get("cut_loose_ends", d.cut_loose_ends)),
            verb_marginal=float(data.get("verb_marginal", d.verb_marginal)),
            map_weight=float(data.get("map_weight", d.map_weight)),
        )


@dataclass(frozen=True)
class ParsedElement:
    """A frame element found in the text: type, span text, character offsets, semantic head word."""

    type: str
    text: str
    start: int
    end: int
    head: str


@dataclass(frozen=True)
class ParsedFrame:
    """A frame found in the text, with its lexical unit as written ("Bring") and as lemmas
    ("bring"), and the CRF's confidence."""

    frame: str
    lexical_unit: str
    elements: tuple[ParsedElement, ...]
    confidence: float
    lemma: str = ""
    #: character offset of the lexical unit in the sentence
    start: int = 0

    def to_command_frame(self) -> CommandFrame:
        """The frame as a CommandFrame (element type -> span text, and the lexical unit's lemma)."""
        return CommandFrame(
            self.frame,
            [(e.type, e.text) for e in self.elements],
            lexical_unit=self.lemma or self.lexical_unit,
        )


@dataclass(frozen=True)
class ParseResult:
    """What the parser understood: frames in sentence order, the tokens it saw, and a reason
    when nothing was understood (or when the input was cut)."""

    text: str
    frames: tuple[CommandFrame, ...] = ()
    tokens: tuple[str, ...] = ()
    reason: str | None = None
    parsed: tuple[ParsedFrame, ...] = field(default=(), repr=False)
    truncated: bool = False
    unknown_verbs: tuple[str, ...] = ()  # "throw" of "throw away the banana", when nothing was understood

    @property
    def cfr(self) -> str:
        """The RoCKIn FBM3 CFR line of the frames ("" when none)."""
        return format_cfr(self.frames)

    def to_dict(self) -> dict[str, Any]:
        """``{"frames": [{"frame", "elements"}], "cfr": ..., "reason"?: ...}`` (JSON-ready)."""
        out: dict[str, Any] = {"frames": [f.to_dict() for f in self.frames], "cfr": self.cfr}
        if self.reason is not None:
            out["reason"] = self.reason
        return out


def is_english_word(word: str) -> bool:
    """Whether `word` is in the English pronouncing dictionary pocketsphinx ships (CMUdict, 126k
    words): "throw" is, "está" and "portami" are not. False where it cannot be read. Loaded once
    (about 1 s), on first use."""
    try:
        from ..asr.domain import load_dictionary

        return word.lower() in load_dictionary()
    except Exception:  # without the dictionary, no verb is named rather than a foreign word
        return False


def _clean(text: object) -> tuple[str, bool, str | None]:
    """Printable text (control characters dropped), whether it was cut, and a rejection reason."""
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="replace")
    if not isinstance(text, str):
        return "", False, f"{NO_COMMAND}: input is not text"
    chars = [c if unicodedata.category(c)[0] != "C" else " " for c in text.replace("\ufffd", " ")]
    clean = " ".join("".join(chars).split())
    if not clean:
        return "", False, f"{NO_COMMAND}: empty input"
    truncated = False
    if len(clean) > MAX_CHARS:
        cut = clean.rfind(" ", 0, MAX_CHARS)
        clean, truncated = clean[: cut if cut > 0 else MAX_CHARS], True
    visible = [c for c in clean if not c.isspace()]
    letters = sum(c.isascii() and c.isalpha() for c in visible)
    if letters < 0.6 * len(visible):
        return clean, truncated, f"{NO_COMMAND}: the input does not look like English text"
    return clean, truncated, None


def _spans(labels: list[str]) -> list[tuple[str, int, int]]:
    """BIO labels -> (type, start, end) token spans."""
    spans: list[tuple[str, int, int]] = []
    cur: list[Any] | None = None
    for i, lab in enumerate(labels):
        tag, _, name = lab.partition("-")
        if tag == "B" or (tag == "I" and (cur is None or cur[0] != name)):
            if cur is not None:
                spans.append((cur[0], cur[1], i))
            cur = [name, i]
        elif tag == "O" and cur is not None:
            spans.append((cur[0], cur[1], i))
            cur = None
    if cur is not None:
        spans.append((cur[0], cur[1], len(labels)))
    return spans


class FrameParser:
    """Two-stage CRF parser (predicates, then frame elements per predicate). Thread-safe."""

    def __init__(self, model_dir: Path, *, decoding: DecodingOptions | None = None) -> None:
        import pycrfsuite

        self.model_dir = model_dir
        meta_path = model_dir / META_FILE
        try:
            self.meta: dict[str, Any] = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            raise FileNotFoundError(f"not a frame-parser model directory: {model_dir} ({err})") from None
        self._predicates = pycrfsuite.Tagger()
        self._predicates.open(str(model_dir / PREDICATES_FILE))
        self._arguments = pycrfsuite.Tagger()
        self._arguments.open(str(model_dir / ARGUMENTS_FILE))
        known = set(self.meta.get("lexical_units", []))
        known.update(lemma for lemmas in FRAME_LEXICON.values() for lemma in lemmas)
        self._known_lemmas = frozenset(known)
        # element types seen with each frame in training: others are never reported for it
        self._allowed: dict[str, frozenset[str]] = {
            k: frozenset(v) for k, v in self.meta.get("frame_elements", {}).items()
        }
        self._frame_labels = [lab for lab in self._predicates.labels() if lab.startswith("B-")]
        self._argument_starts = [lab for lab in self._arguments.labels() if lab.startswith("B-")]
        lemmas_of: dict[str, set[str]] = {k: set(v) for k, v in FRAME_LEXICON.items()}
        for k, v in self.meta.get("frame_lemmas", {}).items():
            lemmas_of.setdefault(k, set()).update(v)
        self._frame_lemmas = {k: frozenset(v) for k, v in lemmas_of.items()}
        # element-type sets seen with each frame in training (joint decoding of frame + elements)
        self._signatures: dict[str, dict[frozenset[str], int]] = {
            frame: {frozenset(k.split("+")) - {""}: int(v) for k, v in sigs.items()}
            for frame, sigs in self.meta.get("signatures", {}).items()
        }
        # per frame, how many training commands evoke it and how many of them have each type
        self._signature_totals: dict[str, tuple[int, dict[str, int]]] = {}
        for frame, counts in self._signatures.items():
            present: dict[str, int] = {}
            for key, c in counts.items():
                for t in key:
                    present[t] = present.get(t, 0) + c
            self._signature_totals[frame] = (sum(counts.values()), present)
        # per frame, log of an upper bound of _signature_p over every element-type set: a
        # candidate frame that cannot win even with it is not labelled (the same result, sooner)
        self._signature_log_bound: dict[str, float] = {}
        for frame, (total, present) in self._signature_totals.items():
            backoff = math.prod(
                max(p, 1.0 - p) for p in ((c + 0.5) / (total + 1.0) for c in present.values())
            )
            bound = (max(self._signatures[frame].values(), default=0) + backoff) / (total + 1.0)
            self._signature_log_bound[frame] = math.log(bound)
        # per frame, how often the map put its clause's place phrases far / near / nowhere
        self._map_relations: dict[str, dict[str, int]] = {
            frame: {str(k): int(v) for k, v in rels.items()}
            for frame, rels in self.meta.get("map_relations", {}).items()
        }
        #: parse-time options: given, else the model's own, else the defaults
        self.decoding = decoding or DecodingOptions.from_dict(self.meta.get("decoding"))
        #: analyse with spaCy exactly as it ships, without the speed-ups of
        #: :mod:`dialogue.nlu.analysis` (the same output, slower; for benchmarks)
        self.plain_spacy = False
        self._subtree = bool(self.meta.get("config", {}).get("subtree_features", False))
        self._lock = threading.Lock()

    @classmethod
    def load(cls, path: str | Path | None = None, *, decoding: DecodingOptions | None = None) -> FrameParser:
        """Load a model directory (default: the model shipped in the package) and spaCy;
        `decoding` overrides the model's parse-time options."""
        parser = cls(Path(path) if path is not None else DEFAULT_MODEL_DIR, decoding=decoding)
        analyse("warm up")  # loads spaCy now rather than on the first command
        return parser

    def parse(
        self, text: str, entities: Sequence[Entity] | None = None, *, memoised: bool = False
    ) -> ParseResult:
        """Parse one command (a sentence, possibly with several frames). Never raises on input.

        `entities`, the semantic map the command is given in, help where words alone are
        ambiguous: in "take the box on the table on the couch" the box standing on the table
        makes "on the couch" a goal (Bringing) rather than part of which box (Taking).
        `memoised` reuses spaCy's analysis of a sentence seen before (evaluation, where the
        same sentences are parsed by many models)."""
        clean, truncated, reason = _clean(text)
        note = f"input cut to its first {len(clean)} characters" if truncated else None
        if reason is not None:
            return ParseResult(text=clean, reason=reason, truncated=truncated)
        tokens = list(analyse_cached(clean)) if memoised else analyse(clean, plain=self.plain_spacy)
        words = tuple(t.text for t in tokens)
        spatial = None
        if entities and self.meta.get("config", {}).get("use_map", False):
            spatial = spatial_relations(tokens, map_points(entities))
        with self._lock:
            parsed, unknown = self._parse_tokens(tokens, spatial)
        # "tell me where the mug is": the clause as a command of its own (one level deep: "tell
        # me to say if ..." is not unwrapped for ever)
        clauses = [] if _REPORTED.get(False) else _reported_clauses(tokens)
        for start, end, prefix, do_at in clauses:
            if any(start <= p.start < end for p in parsed):
                continue  # the CRF read the clause in place
            clause = clean[start:end]
            level = _REPORTED.set(True)
            try:
                found = self.parse(prefix + clause, entities, memoised=memoised).parsed
                if not found and do_at is not None:
                    # "tell me what you see": parsed as the question it reports, "what do you see"
                    at = len(prefix) + do_at
                    asked = self.parse(
                        prefix + clause[:do_at] + "do " + clause[do_at:], entities, memoised=memoised
                    )
                    if not any(e.start < at + 3 and e.end > at for p in asked.parsed for e in p.elements):
                        found = tuple(_without_insert(p, at, 3) for p in asked.parsed)
            finally:
                _REPORTED.reset(level)
            parsed.extend(_shifted(p, start - len(prefix), floor=start) for p in found)
            unknown = [u for u in unknown if u.lower() not in _REPORTING]
        parsed.sort(key=lambda p: p.start)
        if not parsed:
            why = NO_COMMAND
            if unknown:
                why += f" (unknown verb: {', '.join(repr(u) for u in unknown)})"
            if note:
                why += f"; {note}"
            verbs = tuple(u for u in unknown if is_english_word(u))  # not "está" of "¿Dónde está la cocina?"
            return ParseResult(text=clean, tokens=words, reason=why, truncated=truncated, unknown_verbs=verbs)
        return ParseResult(
            text=clean,
            frames=tuple(p.to_command_frame() for p in parsed),
            tokens=words,
            reason=note,
            parsed=tuple(parsed),
            truncated=truncated,
        )

    def _parse_tokens(
        self, tokens: list[Token], spatial: list[str] | None = None
    ) -> tuple[list[ParsedFrame], list[str]]:
        labels = self._predicates.tag(predicate_features(tokens, spatial))
        if self.decoding.verb_marginal > 0:
            labels = self._recover_verbs(tokens, labels)
        predicates = []
        unknown = []
        for frame, start, end in _spans(labels):
            lu = list(range(start, end))
            if not any(tokens[i].lemma in self._known_lemmas for i in lu):
                unknown.append(span_text(tokens, start, end))
                continue
            confidence = self._predicates.marginal(f"B-{frame}", start)
            predicates.append((frame, lu, predicate_head(tokens, lu), confidence))
        heads = [p[2] for p in predicates]
        view = SentenceView(tokens) if predicates else None
        out = []
        for frame, lu, head, confidence in predicates:
            best: tuple[float, str, tuple[list[ParsedElement], list[ParsedElement]], float] | None = None
            lemmas = {tokens[i].lemma for i in lu}
            relation = (
                map_relation(tokens, spatial, head)
                if spatial is not None and self.decoding.map_weight
                else None
            )
            weight = self.decoding.signature_weight
            for cand, marginal in self._candidates(frame, lu[0], confidence, lemmas):
                prior = math.log(max(marginal, 1e-6))
                if relation is not None:
                    where = self.decoding.map_weight * math.log(self._relation_p(cand, relation))
                if best is not None:
                    bound = prior + weight * self._signature_log_bound.get(cand, 0.0)
                    if relation is not None:
                        bound += where
                    if bound < best[0] - 1e-9:
                        continue  # cannot beat the best, whatever elements it would get
                found = self._elements(tokens, cand, lu, head, heads, spatial, view)
                fit = prior + weight * math.log(self._signature_p(cand, found[0]))
                if relation is not None:
                    fit += where
                if best is None or fit > best[0]:
                    best = (fit, cand, found, marginal)
            assert best is not None
            _, frame, (elements, repeats), confidence = best
            # "go to the kitchen and then (to) the bathroom": one frame per coordinated element
            for part in (elements, *_coordinated(tokens, lu, head, elements, repeats)):
                out.append(
                    ParsedFrame(
                        frame,
                        span_text(tokens, lu[0], lu[-1] + 1),
                        tuple(part),
                        round(confidence, 3),
                        lemma=" ".join(tokens[i].lemma for i in lu),
                        start=tokens[lu[0]].idx,
                    )
                )
        if not out and not unknown:
            unknown = [t.text for t in tokens if t.pos == "VERB" and t.lemma not in self._known_lemmas]
        return out, unknown

    def _recover_verbs(self, tokens: list[Token], labels: list[str]) -> list[str]:
        """`labels` with each verb outside them that may evoke a frame given that frame where the
        CRF's marginal there reaches `verb_marginal` (see DecodingOptions); call right after
        tagging, while the tagger holds this sentence."""
        out = list(labels)
        for i, tok in enumerate(tokens):
            if out[i] != "O" or tok.pos != "VERB" or (i + 1 < len(out) and out[i + 1].startswith("I-")):
                continue
            best = max(
                (
                    (self._predicates.marginal(label, i), label)
                    for label in self._frame_labels
                    if tok.lemma in self._frame_lemmas.get(label[2:], frozenset())
                ),
                default=None,
            )
            if best is not None and best[0] >= self.decoding.verb_marginal:
                out[i] = best[1]
        return out

    def _free_particles(self, tokens: list[Token], labels: list[str], lu: list[int]) -> list[str]:
        """`labels` with each particle of the lexical unit's verb taken out of the element it
        was tagged inside ("switch [the light off in the kitchen]"; call right after tagging
        the arguments). The element ends before the particle, and the particle is the element
        that the CRF gives the most probability to start there, if that reaches
        `PARTICLE_MARGINAL` (here Operational_state, "off"). No HuRIC element holds a particle of
        a verb outside it after its first word, so this never cuts a span HuRIC would mark."""
        out = list(labels)
        for i, tok in enumerate(tokens):
            if tok.dep != "prt" or tok.head not in lu or not out[i].startswith("I-"):
                continue
            inside = out[i]
            j = i + 1
            while j < len(out) and out[j] == inside:
                out[j] = "O"  # what followed the particle in that span is no part of it
                j += 1
            m, label = max((self._arguments.marginal(lab, i), lab) for lab in self._argument_starts)
            out[i] = label if m >= PARTICLE_MARGINAL else "O"
        return out

    def _candidates(
        self, frame: str, start: int, confidence: float, lemmas: set[str]
    ) -> list[tuple[str, float]]:
        """The tagged frame and the others the CRF gives some probability at the lexical unit,
        among those this verb evokes (in training or in the lexicon: "take" -> Bringing, Taking)."""
        out = [(frame, confidence)]
        for label in self._frame_labels:
            other = label[2:]
            if other != frame and lemmas & self._frame_lemmas.get(other, frozenset()):
                m = self._predicates.marginal(label, start)
                if m >= self.decoding.candidate_marginal:
                    out.append((other, m))
        return out

    def _relation_p(self, frame: str, relation: str) -> float:
        """P(map relation of the clause | frame) from the training commands with a map, add-half
        smoothed over the three relations (1/3 for a frame never seen with a map)."""
        counts = self._map_relations.get(frame, {})
        return (counts.get(relation, 0) + 0.5) / (sum(counts.values()) + 1.5)

    def _signature_p(self, frame: str, elements: Sequence[ParsedElement]) -> float:
        """P(this set of element types | frame) from the training commands, add-one smoothed
        over a naive-Bayes back-off (each type present or not on its own), so a Bringing with
        neither Goal nor Beneficiary (1 in 128 in HuRIC) loses to a Taking with a Theme only."""
        counts = self._signatures.get(frame)
        if not counts:
            return 1.0
        types = {e.type for e in elements}
        total, present = self._signature_totals[frame]
        backoff = 1.0
        for t in set(present) | types:
            p = (present.get(t, 0) + 0.5) / (total + 1.0)
            backoff *= p if t in types else 1.0 - p
        return (counts.get(frozenset(types), 0) + backoff) / (total + 1.0)

    def _elements(
        self,
        tokens: list[Token],
        frame: str,
        lu: list[int],
        head: int,
        heads: list[int],
        spatial: list[str] | None,
        view: SentenceView | None = None,
    ) -> tuple[list[ParsedElement], list[ParsedElement]]:
        """The elements (one per type), and later spans of a type already found."""
        feats = argument_features(
            tokens,
            frame=frame,
            predicate=head,
            lexical_unit=lu,
            other_predicates=heads,
            spatial=spatial,
            view=view,
            subtree=self._subtree,
        )
        elements: list[ParsedElement] = []
        repeats: list[ParsedElement] = []
        seen = set()
        allowed = self._allowed.get(frame)
        labels = self._free_particles(tokens, self._arguments.tag(feats), lu)
        for etype, s0, e0 in _spans(labels):
            s, e = _trim(tokens, s0, e0)
            if self.decoding.cut_loose_ends:
                s, e = _trim(tokens, *_cut_loose_ends(tokens, s, e))
            if s >= e or any(s <= i < e for i in lu):
                continue
            if allowed is not None and etype not in allowed:
                continue
            for ps, pe in _split_joined(tokens, s, e):
                (repeats if etype in seen else elements).append(_make_element(tokens, etype, ps, pe))
                seen.add(etype)
        return elements, repeats


def _coordinated(
    tokens: list[Token],
    lu: list[int],
    head: int,
    elements: list[ParsedElement],
    repeats: list[ParsedElement],
) -> list[list[ParsedElement]]:
    """Elements of the same type coordinated with one of `elements`, each on its own (one
    frame each): "to the kitchen and then to the bathroom" (the CRF tags both Goals), and
    the elided "to the kitchen and then in the bathroom" (a prepositional phrase coordinated
    with the verb, after an element that starts with a preposition)."""
    if not elements:
        return []
    taken = {i for e in elements for i in _token_range(tokens, e)} | set(lu)
    out: list[list[ParsedElement]] = []
    last = {e.type: e for e in elements}
    for e in repeats:
        first = last.get(e.type)
        if first is not None and first.end <= e.start and _joined(tokens, first, e):
            out.append([e])
            last[e.type] = e
            taken.update(_token_range(tokens, e))
    for t in tokens:
        if t.i in taken or t.pos != "ADP" or t.dep != "conj" or t.head != head:
            continue
        before = [e for e in elements + [x for part in out for x in part] if e.end <= t.idx]
        prior = max(before, key=lambda e: e.end, default=None)
        if prior is None or tokens[_token_range(tokens, prior)[0]].pos != "ADP":
            continue
        end = _subtree(tokens, t.i)[1]
        if any(i in taken for i in range(t.i, end)):
            continue
        piece = _make_element(tokens, prior.type, t.i, end)
        if _joined(tokens, prior, piece):
            out.append([piece])
            taken.update(range(t.i, end))
    return out


#: "tell me where the mug is": verbs that ask for their clause to be answered (no HuRIC frame)
_REPORTING = frozenset(["tell", "say"])
#: set while a reported clause is parsed (per thread: parse is called from several)
_REPORTED: contextvars.ContextVar[bool] = contextvars.ContextVar("reported_clause")


def _reported_clauses(tokens: list[Token]) -> list[tuple[int, int, str, int | None]]:
    """The clauses a user asks to be told ("tell me | where the mug is", "can you tell me | if
    the door is open") as (start char, end char, prefix, do_at): each is parsed as a command of
    its own, a yes/no one ("if", "whether") as "check if ...". `do_at` is where, in the clause,
    a question would put "do" ("what | you see" -> "what do you see"), when it would."""
    out: list[tuple[int, int, str, int | None]] = []
    for t in tokens:
        if t.lemma not in _REPORTING or t.pos != "VERB":
            continue
        for c in tokens:
            if c.head != t.i or c.dep != "ccomp" or c.i == t.i:
                continue
            s, e = _subtree(tokens, c.i)
            if s <= t.i:
                continue
            start, end = tokens[s].idx, tokens[e - 1].idx + len(tokens[e - 1].text)
            if any(a <= start and end <= b for a, b, _, _ in out):
                continue  # inside a clause already taken ("tell me if you can tell me ...")
            do_at = None
            if (
                e - s >= 3
                and tokens[s].tag in ("WP", "WRB", "WDT")
                and tokens[s + 1].lower in ("you", "i", "we", "they")
                and tokens[s + 1].dep == "nsubj"
                and tokens[s + 1].head == s + 2
                and tokens[s + 2].pos == "VERB"
                and tokens[s + 2].tag in ("VB", "VBP")
            ):
                do_at = tokens[s + 1].idx - start
            out.append((start, end, "check " if tokens[s].lower in ("if", "whether") else "", do_at))
    return out


def _without_insert(frame: ParsedFrame, at: int, n: int) -> ParsedFrame:
    """A frame parsed from a text with `n` characters inserted at `at`, with the offsets of the
    text without them (no element may overlap the insert)."""

    def back(x: int) -> int:
        return x - n if x >= at + n else x

    elements = tuple(replace(e, start=back(e.start), end=back(e.end)) for e in frame.elements)
    return replace(frame, elements=elements, start=back(frame.start))


def _shifted(frame: ParsedFrame, by: int, *, floor: int) -> ParsedFrame:
    """A frame parsed from a part of the sentence, with offsets in the whole sentence (a lexical
    unit the prefix added, "check", is put at the clause's start, `floor`)."""
    elements = tuple(replace(e, start=e.start + by, end=e.end + by) for e in frame.elements)
    return replace(frame, elements=elements, start=max(frame.start + by, floor))


def _subtree(tokens: list[Token], i: int) -> tuple[int, int]:
    """The token range [first, last + 1) of `i` and everything that depends on it."""
    inside = []
    for j in range(len(tokens)):
        k, hops = j, 0
        while k != i and tokens[k].head != k and hops < len(tokens):
            k, hops = tokens[k].head, hops + 1
        if k == i:
            inside.append(j)
    return min(inside), max(inside) + 1


def _make_element(tokens: list[Token], etype: str, s: int, e: int) -> ParsedElement:
    h = semantic_head(tokens, s, e)
    end_char = tokens[e - 1].idx + len(tokens[e - 1].text)
    return ParsedElement(etype, span_text(tokens, s, e), tokens[s].idx, end_char, tokens[h].text)


def _token_range(tokens: list[Token], element: ParsedElement) -> list[int]:
    return [t.i for t in tokens if element.start <= t.idx < element.end]


#: What may stand between two coordinated elements: "and", "then", "after that", commas ("or"
#: offers a choice: "to the kitchen or to the bedroom" stays one element).
_JOINERS = frozenset(["and", "then", "also", "after", "that", ",", "finally"])


def _joined(tokens: list[Token], first: ParsedElement, second: ParsedElement) -> bool:
    """Whether only a coordination ("and then", ",", "then") stands between two elements."""
    return _is_join([t for t in tokens if first.end <= t.idx < second.start])


def _is_join(between: Sequence[Token]) -> bool:
    return (
        bool(between)
        and all(t.lower in _JOINERS for t in between)
        and any(t.dep == "cc" or t.text == "," or t.lower == "then" for t in between)
    )


def _split_joined(tokens: list[Token], start: int, end: int) -> list[tuple[int, int]]:
    """A prepositional span cut where a coordination starts another one: the CRF may tag "to
    the kitchen and after that to the bedroom" (or "... then to the bedroom") as one Goal; it
    is two. A span that does not start with a preposition is left whole ("the mug and the
    book" is one Theme, as HuRIC marks it), and so is one whose second part does not ("between
    the table and the chair")."""
    if end - start < 4 or tokens[start].pos != "ADP":
        return [(start, end)]
    i = start + 1
    while i < end:
        if tokens[i].lower in _JOINERS and tokens[i - 1].lower not in _JOINERS:
            k = i
            while k < end and tokens[k].lower in _JOINERS:
                k += 1
            if k < end and tokens[k].pos == "ADP" and _is_join(tokens[i:k]):
                first = _trim(tokens, start, i)
                if first[0] < first[1]:
                    return [first, *_split_joined(tokens, k, end)]
            i = k
        else:
            i += 1
    return [(start, end)]


def _trim(tokens: list[Token], start: int, end: int) -> tuple[int, int]:
    """Drop punctuation at the edges of a span (HuRIC spans never include it)."""
    while start < end and tokens[start].pos == "PUNCT":
        start += 1
    while end > start and tokens[end - 1].pos == "PUNCT":
        end -= 1
    return start, end


_LOOSE_DEPS = frozenset(["cc", "conj", "advmod", "npadvmod"])


def _span_roots(tokens: list[Token], start: int, end: int) -> list[int]:
    return [i for i in range(start, end) if not start <= tokens[i].head < end or tokens[i].head == i]


def _cut_loose_ends(tokens: list[Token], start: int, end: int) -> tuple[int, int]:
    """Cut [start, end) before a later root that is an adverbial or a coordination hanging
    outside the span ("me slowly" -> "me"), and drop a leading one ("quickly to the corner")."""
    roots = _span_roots(tokens, start, end)
    if len(roots) < 2:
        return start, end
    if tokens[roots[0]].dep in _LOOSE_DEPS and roots[0] == start:
        start = roots[1]
        roots = roots[1:]
    for r in roots[1:]:
        if tokens[r].dep in _LOOSE_DEPS:
            end = r
            break
    return start, end
