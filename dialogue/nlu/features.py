"""Token features for the two CRF stages.

Stage 1 (predicates) sees each token with its lexical, syntactic and window features.
Stage 2 (frame elements) sees each token relative to one predicate: the frame, the side and
distance, the dependency link to the predicate (via which child of it the token hangs:
"prep:to", "dobj", "dative"), and whether another predicate lies in between.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

from .analysis import Token
from .lexicon import frames_for_lemma

if TYPE_CHECKING:
    from ..grounding import Entity

__all__ = [
    "NEAR_DISTANCE",
    "MapPoints",
    "SentenceView",
    "argument_features",
    "map_points",
    "map_relation",
    "predicate_features",
    "spatial_relations",
]

#: Name (lower case: "table", "coffee table") -> positions (x, y) of the map entities it names.
MapPoints = dict[str, list[tuple[float, float]]]
#: Two entities this close (map units: HuRIC's grid, metres in our worlds) are "near".
NEAR_DISTANCE = 3.0

FeatureSeq = list[list[str]]


_DIRECTIONS = frozenset(
    [
        "left",
        "right",
        "forward",
        "forwards",
        "backward",
        "backwards",
        "back",
        "ahead",
        "straight",
        "around",
        "up",
        "down",
    ]
)
_DEICTIC = frozenset(["here", "there", "this", "that", "these", "those"])
_STATES = frozenset(["on", "off"])


def _word_class(tok: Token) -> str:
    """A coarse class that generalises across words: direction, deictic, -ly adverb, number, ..."""
    w = tok.lower
    if w in _DIRECTIONS:
        return "DIR"
    if w in _STATES:
        return "STATE"
    if w in _DEICTIC:
        return "DEIXIS"
    if tok.pos == "ADV" and w.endswith("ly"):
        return "LYADV"
    if tok.pos == "NUM" or w.isdigit():
        return "NUM"
    if tok.pos == "PRON":
        return "PRON-" + (
            "2" if w in ("you", "your") else ("1" if w in ("i", "me", "my", "us", "our") else "3")
        )
    return tok.pos


def _shape(text: str) -> str:
    if text.isalpha():
        return "lower" if text.islower() else ("title" if text.istitle() else "mixed")
    if text.isdigit():
        return "digit"
    return "other"


def _ancestors(tokens: Sequence[Token], i: int) -> list[int]:
    """Indices from i's head up to the root (bounded, so a malformed tree cannot loop)."""
    chain: list[int] = []
    cur = i
    for _ in range(len(tokens)):
        head = tokens[cur].head
        if head == cur:
            break
        chain.append(head)
        cur = head
    return chain


def _children(tokens: Sequence[Token]) -> list[list[int]]:
    kids: list[list[int]] = [[] for _ in tokens]
    for t in tokens:
        if t.head != t.i:
            kids[t.head].append(t.i)
    return kids


def _lexical(tok: Token, prefix: str = "") -> list[str]:
    return [
        f"{prefix}w={tok.lower}",
        f"{prefix}l={tok.lemma}",
        f"{prefix}p={tok.pos}",
        f"{prefix}t={tok.tag}",
        f"{prefix}d={tok.dep}",
    ]


def map_points(entities: Iterable[Entity]) -> MapPoints:
    """Name -> (x, y) positions of a semantic map's entities (each full name and its last word)."""
    points: MapPoints = {}
    for e in entities:
        if e.position_m is None:
            continue
        xy = (float(e.position_m[0]), float(e.position_m[1]))
        for name in e.names():
            words = name.split()
            for key in {name, words[-1]} if words else ():
                points.setdefault(key, []).append(xy)
    return points


def _points(tokens: Sequence[Token], i: int, points: MapPoints) -> list[tuple[float, float]]:
    tok = tokens[i]
    if i > 0 and f"{tokens[i - 1].lower} {tok.lower}" in points:  # "coffee table"
        return points[f"{tokens[i - 1].lower} {tok.lower}"]
    return points.get(tok.lower) or points.get(tok.lemma) or []


def spatial_relations(tokens: Sequence[Token], points: MapPoints | None) -> list[str]:
    """Per token, where the semantic map puts a place phrase after a verb's object, relative to
    that object: "near" ("take the mug on the table": the mug is on it, so the phrase says which
    mug) or "far" ("take the box on the couch": a goal), "" when unknown or not such a phrase.
    The tag covers the phrase from its preposition to its noun."""
    out = [""] * len(tokens)
    if not points:
        return out
    n = len(tokens)
    for v in range(n):
        if tokens[v].pos != "VERB":
            continue
        obj: list[tuple[float, float]] = []
        for j in range(v + 1, n):
            tok = tokens[j]
            if tok.pos in ("VERB", "AUX"):
                break
            if tok.pos not in ("NOUN", "PROPN"):
                continue
            where = _points(tokens, j, points)
            if tok.dep != "pobj":
                if not obj and where:
                    obj = where
                continue
            if not obj or not where:
                continue
            d = min(math.dist(a, b) for a in obj for b in where)
            rel = "near" if d <= NEAR_DISTANCE else "far"
            start = tok.head if tokens[tok.head].pos == "ADP" and tok.head < j else j
            for k in range(start, j + 1):
                out[k] = out[k] or rel
    return out


def map_relation(tokens: Sequence[Token], spatial: Sequence[str], head: int) -> str:
    """Where the map puts the place phrases of the clause of verb `head` (the words after it, up
    to the next verb), relative to its object (see :func:`spatial_relations`): "far" if any is
    far from it (a destination: "take the box on the table on the couch"), else "near" if any is
    near, else "-"."""
    rels = set()
    for j in range(head + 1, len(tokens)):
        if tokens[j].pos in ("VERB", "AUX"):
            break
        if spatial[j]:
            rels.add(spatial[j])
    return "far" if "far" in rels else ("near" if rels else "-")


def predicate_features(tokens: Sequence[Token], spatial: Sequence[str] | None = None) -> FeatureSeq:
    """Stage-1 features: one list of feature strings per token (`spatial`: see
    :func:`spatial_relations`)."""
    kids = _children(tokens)
    n = len(tokens)
    out: FeatureSeq = []
    for tok in tokens:
        head = tokens[tok.head]
        f = ["bias", *_lexical(tok), f"shape={_shape(tok.text)}", f"pl={tok.pos}|{tok.lemma}"]
        f.append(f"cls={_word_class(tok)}")
        f += [f"hl={head.lemma}", f"hp={head.pos}", f"hd={head.dep}", f"dl={tok.dep}|{tok.lemma}"]
        if tok.head == tok.i:
            f.append("root")
        if tok.i == 0:
            f.append("first")
        for frame in frames_for_lemma(tok.lemma):
            f += [f"lex={frame}", f"lexp={frame}|{tok.pos}"]
        for c in kids[tok.i]:
            child = tokens[c]
            f.append(f"cd={child.dep}")
            if child.dep in ("prep", "prt", "advmod", "expl", "dative", "agent") or child.pos == "ADP":
                f.append(f"cdl={child.dep}|{child.lemma}")
                f.append(f"lcdl={tok.lemma}|{child.dep}|{child.lemma}")
            if child.dep in ("dobj", "attr", "nsubj", "dative"):
                f.append(f"lcd={tok.lemma}|{child.dep}")
        for off in (-2, -1, 1, 2):
            j = tok.i + off
            if 0 <= j < n:
                f += [f"{off}l={tokens[j].lemma}", f"{off}p={tokens[j].pos}"]
            else:
                f.append(f"{off}pad")
        f.append(f"ch={tok.chunk}")
        if tok.pos in ("VERB", "AUX"):
            # what follows in the clause: "take X to Y" (Bringing) vs "take X" (Taking)
            n_preps = 0
            for j in range(tok.i + 1, n):
                nxt = tokens[j]
                if nxt.pos in ("VERB", "AUX") or nxt.dep == "cc":
                    break
                if nxt.lower in ("of", "with"):  # attach to nouns: "the bottle of water"
                    continue
                if nxt.pos == "ADP" or nxt.lower in ("me", "here", "there", "on", "off", "up", "down"):
                    f.append(f"rc={nxt.lower}")
                    f.append(f"lrc={tok.lemma}|{nxt.lower}")
                    n_preps += nxt.pos == "ADP"
            # "take the box on the table on the couch": a second place phrase is a goal
            npp = str(min(n_preps, 2))
            f += [f"npp={npp}", f"lnpp={tok.lemma}|{npp}"]
            if spatial is not None:
                rels: list[str] = []
                for j in range(tok.i + 1, n):
                    if tokens[j].pos in ("VERB", "AUX"):
                        break
                    if spatial[j] and (not rels or spatial[j - 1] != spatial[j] or tokens[j].pos == "ADP"):
                        rels.append(spatial[j])
                if rels:
                    f += [f"mapLast={rels[-1]}", f"lmapLast={tok.lemma}|{rels[-1]}"]
                    if "far" in rels:
                        f += ["mapFar", f"lmapFar={tok.lemma}"]
        if tok.i > 0:
            f.append(f"bg-={tokens[tok.i - 1].lemma}|{tok.lemma}")
        if tok.i + 1 < n:
            f.append(f"bg+={tok.lemma}|{tokens[tok.i + 1].lemma}")
        out.append(f)
    return out


def _bucket(d: int) -> str:
    a = abs(d)
    b = str(a) if a <= 3 else ("4-5" if a <= 5 else "6+")
    return ("-" if d < 0 else "+") + b


class SentenceView:
    """What :func:`argument_features` needs of a sentence regardless of the predicate: children,
    ancestor chains, frame-independent token features. Build it once per sentence when
    labelling elements for several predicates or candidate frames."""

    __slots__ = ("chains", "classes", "kids", "left", "right", "static")

    def __init__(self, tokens: Sequence[Token]) -> None:
        n = len(tokens)
        self.kids = _children(tokens)
        self.chains = [_ancestors(tokens, i) for i in range(n)]
        # each token's subtree edges (the span the token heads), for the subtree features
        self.left = list(range(n))
        self.right = list(range(n))
        for i in range(n):
            for a in self.chains[i]:
                self.left[a] = min(self.left[a], i)
                self.right[a] = max(self.right[a], i)
        self.classes = [_word_class(tok) for tok in tokens]
        self.static: FeatureSeq = []
        for tok in tokens:
            i = tok.i
            head = tokens[tok.head]
            prev_chunk = tokens[i - 1].chunk if i > 0 else "-"
            f = ["bias", *_lexical(tok), f"hl={head.lemma}", f"hp={head.pos}", f"cls={self.classes[i]}"]
            f += [f"suf={tok.lower[-3:]}", f"ch={tok.chunk}", f"chtr={prev_chunk}|{tok.chunk}"]
            if self.kids[i]:
                f.append(f"nk={min(len(self.kids[i]), 3)}")
            for off in (-1, 1):
                j = i + off
                if 0 <= j < n:
                    f += [f"{off}l={tokens[j].lemma}", f"{off}p={tokens[j].pos}", f"{off}d={tokens[j].dep}"]
                else:
                    f.append(f"{off}pad")
            self.static.append(f)


def argument_features(
    tokens: Sequence[Token],
    *,
    frame: str,
    predicate: int,
    lexical_unit: Sequence[int],
    other_predicates: Sequence[int] = (),
    spatial: Sequence[str] | None = None,
    view: SentenceView | None = None,
    subtree: bool = False,
) -> FeatureSeq:
    """Stage-2 features of every token relative to one predicate (its head token index);
    `spatial`: see :func:`spatial_relations`; `view`: this sentence's :class:`SentenceView`
    (built here when not given); `subtree`: also the span-boundary features of
    :func:`_subtree_features` (where the token lies in its phrase's dependency subtree)."""
    v = view if view is not None else SentenceView(tokens)
    kids, chains = v.kids, v.chains
    n = len(tokens)
    pred = tokens[predicate]
    lu = set(lexical_unit)
    others = [q for q in other_predicates if q != predicate]
    ancestors_of_pred = set(chains[predicate])
    anchors: list[int | None] = []  # the child of the predicate each token hangs under (None: not under it)
    for i in range(n):
        chain = chains[i]
        if i != predicate and predicate in chain:
            k = chain.index(predicate)
            anchors.append(chain[k - 1] if k > 0 else i)
        else:
            anchors.append(None)
    fl = f"Fl={frame}|{pred.lemma}"
    out: FeatureSeq = []
    for tok in tokens:
        i = tok.i
        head = tokens[tok.head]
        cls = v.classes[i]
        f = [*v.static[i], f"F={frame}", fl, f"Fp={frame}|{tok.pos}", f"Fd={frame}|{tok.dep}"]
        f += [f"Fcls={frame}|{cls}", f"Fch={frame}|{tok.chunk}"]
        if tok.pos == "ADP":
            f.append(f"adpHead={'pred' if tok.head == predicate else head.pos}")
        if spatial is not None and spatial[i]:
            f += [f"map={spatial[i]}", f"Fmap={frame}|{spatial[i]}"]
            if i == 0 or spatial[i - 1] != spatial[i] or tok.pos == "ADP":
                f.append(f"Fmap0={frame}|{spatial[i]}")
        if tok.pos not in ("NOUN", "PROPN", "ADJ", "NUM"):
            f.append(f"Fw={frame}|{tok.lower}")
        if i in lu:
            f.append("inLU")
        rel = _bucket(i - predicate) if i != predicate else "0"
        f += [f"rel={rel}", f"Frel={frame}|{rel}", f"Fside={frame}|{'L' if i < predicate else 'R'}"]
        chain = chains[i]
        if predicate in chain:
            # the child of the predicate under which this token hangs
            k = chain.index(predicate)
            anchor = tokens[chain[k - 1]] if k > 0 else tok
            a = f"{anchor.dep}|{anchor.lemma}" if anchor.pos in ("ADP", "PART", "ADV", "PRON") else anchor.dep
            acls = v.classes[anchor.i]
            f += [f"a={a}", f"Fa={frame}|{a}", f"Fal={frame}|{anchor.dep}|{pred.lemma}", f"depth={min(k, 3)}"]
            f += [f"Facls={frame}|{anchor.dep}|{acls}", f"acls={anchor.dep}|{acls}"]
            if anchor.pos == "ADP":  # what the phrase is about: "to your left" (a direction)
                pobj = next((c for c in kids[anchor.i] if tokens[c].dep == "pobj"), None)
                if pobj is not None:
                    pcls = v.classes[pobj]
                    f += [f"Fapc={frame}|{anchor.lemma}|{pcls}", f"apc={anchor.lemma}|{pcls}"]
            f.append(f"Fad={frame}|{a}|{min(k, 3)}")
            if anchor.i == i:
                f.append("anchor")
            if others and any(q in chain[:k] for q in others):
                f.append("underOtherPred")
        elif i in ancestors_of_pred:
            f += ["predAncestor", f"Fpa={frame}|{tok.dep}"]
        else:
            f.append("nosub")
            top = chain[-1] if chain else i
            f.append(f"Fns={frame}|{tokens[top].dep}|{tok.dep}")
        lo, hi = sorted((i, predicate))
        if any(lo < q < hi for q in others):
            f.append("crossPred")
        if i > 0 and anchors[i] != anchors[i - 1]:
            own = anchors[i]
            f.append("anchorStart")
            f.append(f"Fas={frame}|{tokens[own].dep if own is not None else '-'}")
        if i + 1 < n and anchors[i] != anchors[i + 1]:
            f.append("anchorEnd")
        nearest = min([predicate, *others], key=lambda q: (abs(q - i), q != predicate))
        f.append("nearest" if nearest == predicate else "notNearest")
        if subtree:
            f += _subtree_features(tokens, v, i, predicate, anchors[i], frame)
        out.append(f)
    return out


#: Dependency relations that open a phrase a span may or may not take in ("the cup | that is on
#: the table", "to the kitchen | and then", "me | slowly").
_CLAUSE_DEPS = frozenset(["relcl", "acl", "advcl", "conj", "cc", "advmod", "npadvmod", "prep", "appos"])


def _subtree_features(
    tokens: Sequence[Token], v: SentenceView, i: int, predicate: int, anchor: int | None, frame: str
) -> list[str]:
    """Span-boundary features: is the token the first / last of its anchor's subtree (the phrase
    under the predicate's child) and of its own head's subtree, the clause-like relation
    (relcl, conj, prep, advmod, ...) nearest the anchor between the token and the anchor (the
    kind of attachment a span would have to take in), and where the token lies relative to the
    phrase's head word."""
    f: list[str] = []
    if anchor is None:
        return f
    if i == v.left[anchor]:
        f.append("aL")
    if i == v.right[anchor]:
        f += ["aR", f"FaR={frame}|{tokens[anchor].dep}"]
    head = tokens[i].head
    if head != i and head != predicate:
        if i == v.left[head]:
            f.append("hL")
        if v.right[i] == v.right[head]:
            f.append("hR")
    rel = "-"
    cur = i
    for a in v.chains[i]:
        if cur == anchor:
            break
        if tokens[cur].dep in _CLAUSE_DEPS:
            rel = tokens[cur].dep
        cur = a
    f += [f"sub={rel}", f"Fsub={frame}|{tokens[anchor].dep}|{rel}"]
    phrase_head = anchor
    if tokens[anchor].pos == "ADP":
        phrase_head = next((c for c in v.kids[anchor] if tokens[c].dep == "pobj"), anchor)
    if i == phrase_head:
        f.append("phraseHead")
    elif i > phrase_head:
        f.append(f"afterHead={rel}")
    return f
