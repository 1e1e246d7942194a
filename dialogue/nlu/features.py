"""Token features for the two CRF stages.

Stage 1 (predicates) sees each token with its lexical, syntactic and window features.
Stage 2 (frame elements) sees each token relative to one predicate: the frame, the side and
distance, the dependency link to the predicate (via which child of it the token hangs:
"prep:to", "dobj", "dative"), and whether another predicate lies in between.
"""

from __future__ import annotations

from collections.abc import Sequence

from .analysis import Token
from .lexicon import frames_for_lemma

__all__ = ["argument_features", "predicate_features"]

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


def predicate_features(tokens: Sequence[Token]) -> FeatureSeq:
    """Stage-1 features: one list of feature strings per token."""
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
        if tok.pos in ("VERB", "AUX"):
            # what follows in the clause: "take X to Y" (Bringing) vs "take X" (Taking)
            for j in range(tok.i + 1, n):
                nxt = tokens[j]
                if nxt.pos in ("VERB", "AUX") or nxt.dep == "cc":
                    break
                if nxt.lower in ("of", "with"):  # attach to nouns: "the bottle of water"
                    continue
                if nxt.pos == "ADP" or nxt.lower in ("me", "here", "there", "on", "off", "up", "down"):
                    f.append(f"rc={nxt.lower}")
                    f.append(f"lrc={tok.lemma}|{nxt.lower}")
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


def argument_features(
    tokens: Sequence[Token],
    *,
    frame: str,
    predicate: int,
    lexical_unit: Sequence[int],
    other_predicates: Sequence[int] = (),
) -> FeatureSeq:
    """Stage-2 features of every token relative to one predicate (its head token index)."""
    kids = _children(tokens)
    n = len(tokens)
    pred = tokens[predicate]
    lu = set(lexical_unit)
    others = [q for q in other_predicates if q != predicate]
    ancestors_of_pred = set(_ancestors(tokens, predicate))
    anchors = []  # the child of the predicate each token hangs under (None: not under it)
    for tok in tokens:
        chain = [tok.i, *_ancestors(tokens, tok.i)]
        k = chain.index(predicate) if predicate in chain else -1
        anchors.append(chain[k - 1] if k > 0 else None)
    out: FeatureSeq = []
    for tok in tokens:
        i = tok.i
        head = tokens[tok.head]
        f = ["bias", *_lexical(tok), f"F={frame}", f"Fl={frame}|{pred.lemma}"]
        f += [f"hl={head.lemma}", f"hp={head.pos}", f"Fp={frame}|{tok.pos}", f"Fd={frame}|{tok.dep}"]
        cls = _word_class(tok)
        f += [f"cls={cls}", f"Fcls={frame}|{cls}", f"suf={tok.lower[-3:]}"]
        if tok.pos not in ("NOUN", "PROPN", "ADJ", "NUM"):
            f.append(f"Fw={frame}|{tok.lower}")
        if i in lu:
            f.append("inLU")
        rel = _bucket(i - predicate) if i != predicate else "0"
        f += [f"rel={rel}", f"Frel={frame}|{rel}", f"Fside={frame}|{'L' if i < predicate else 'R'}"]
        chain = _ancestors(tokens, i)
        if predicate in chain:
            # the child of the predicate under which this token hangs
            k = chain.index(predicate)
            anchor = tokens[chain[k - 1]] if k > 0 else tok
            a = f"{anchor.dep}|{anchor.lemma}" if anchor.pos in ("ADP", "PART", "ADV", "PRON") else anchor.dep
            acls = _word_class(anchor)
            f += [f"a={a}", f"Fa={frame}|{a}", f"Fal={frame}|{anchor.dep}|{pred.lemma}", f"depth={min(k, 3)}"]
            f += [f"Facls={frame}|{anchor.dep}|{acls}"]
            f.append(f"Fad={frame}|{a}|{min(k, 3)}")
            if anchor.i == i:
                f.append("anchor")
            if any(q in chain[:k] for q in others):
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
        if kids[i]:
            f.append(f"nk={min(len(kids[i]), 3)}")
        for off in (-1, 1):
            j = i + off
            if 0 <= j < n:
                f += [f"{off}l={tokens[j].lemma}", f"{off}p={tokens[j].pos}", f"{off}d={tokens[j].dep}"]
            else:
                f.append(f"{off}pad")
        out.append(f)
    return out
