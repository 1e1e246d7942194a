"""Error analysis of held-out predictions against the official HuRIC annotation.

Every difference between a gold command and the parser's output becomes one *event*:

- ``frame set``: a gold frame with no predicted frame of that name (or a predicted frame
  with no gold one); its elements go with it;
- ``span boundary``: same frame and element type, overlapping spans, different words;
- ``element type``: an overlapping predicted span of the same frame has another type;
- ``missing element``: a gold element nothing predicted overlaps;
- ``spurious element``: a predicted element no gold element overlaps.

Each event is then checked against the *training subcorpora* (the four the model was trained
on): how often they annotate the same thing the held-out subcorpus's way (`n_gold`) and how
often the way the model predicted (`n_pred`). The convention is ``majority`` (the training
subcorpora mostly do it the held-out way: a model could learn it), ``minority`` (seen, but
outvoted) or ``absent`` (never seen: no training-time change can learn it from HuRIC). What
counts as "the same thing" per category:

- frame set: the lexical unit's lemma with the gold frame and its element-type shape ("take"
  + Bringing{Goal:on, Theme}; absent if never seen), against the lemma's count with the
  predicted frame (or left unframed);
- span boundary: the dependency relation of the words the two spans disagree on (the root of
  the difference: "prep" for "the cup | on the table", "advmod" for "me | slowly"), for this
  frame and element type: spans that take such a word in vs spans that leave an adjacent or
  dependent one out;
- element type: the span's marker (its first word if a preposition, adverb, particle or
  pronoun, else its semantic head's lemma) labelled the gold type vs the predicted type, in
  this frame;
- missing / spurious element: the marker annotated with that type in this frame vs present in
  the sentence of such a frame but outside all its elements.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .analysis import Token, analyse_cached, semantic_head
from .data import AnnotatedCommand, AnnotatedElement, AnnotatedFrame

__all__ = ["CATEGORIES", "analyse_errors", "format_errors", "normalise_commands"]

CATEGORIES = ("frame set", "span boundary", "element type", "missing element", "spurious element")
CONVENTIONS = ("majority", "minority", "absent")


def _norm(text: str) -> str:
    return " ".join(text.lower().strip(" .,;:!?\"'").split())


def _tok_range(tokens: Sequence[Token], start: int | None, end: int | None) -> list[int]:
    if start is None or end is None:
        return []
    return [t.i for t in tokens if t.idx < end and t.idx + len(t.text) > start]


def _attach(tokens: Sequence[Token], i: int, lu: Sequence[int]) -> str:
    """ "@verb" when token i hangs directly on the lexical unit, else "@other" (the subject
    "you" of "could you go ... and take it" is "@other" for Taking)."""
    return "@verb" if tokens[i].head in lu and tokens[i].head != i else "@other"


def _marker(tokens: Sequence[Token], span: Sequence[int], lu: Sequence[int]) -> str:
    """The span's first word if a preposition, adverb, particle or pronoun, else its semantic
    head (the lemma of a noun, the word otherwise), with where the span hangs (_attach)."""
    if not span:
        return "?"
    roots = [i for i in span if tokens[i].head not in span or tokens[i].head == i]
    where = _attach(tokens, (roots or list(span))[0], lu)
    first = tokens[span[0]]
    if first.pos in ("ADP", "ADV", "PART", "PRON"):
        return _word(first) + where
    return _word(tokens[semantic_head(list(tokens), span[0], span[-1] + 1)]) + where


def _word(tok: Token) -> str:
    """A noun's lemma, another word as written ("can" the noun is not "can" the verb)."""
    return tok.lemma if tok.pos in ("NOUN", "PROPN") else f"{tok.lower}/{tok.pos}"


def _lu_lemma(tokens: Sequence[Token], lu: Sequence[int]) -> str:
    verbs = [i for i in lu if tokens[i].pos in ("VERB", "AUX")]
    return tokens[(verbs or list(lu) or [0])[0]].lemma if tokens else "?"


@dataclass
class _Span:
    type: str
    tokens: list[int]
    text: str
    marker: str


@dataclass
class _Frame:
    name: str
    lemma: str
    lu: list[int]
    elements: list[_Span]

    def items(self, tokens: Sequence[Token]) -> frozenset[str]:
        """Its element types, each with its preposition where it starts with one ("Goal:on")."""
        parts = set()
        for e in self.elements:
            first = tokens[e.tokens[0]] if e.tokens else None
            parts.add(e.type + (f":{first.lower}" if first is not None and first.pos == "ADP" else ""))
        return frozenset(parts)


def _gold_frames(cmd: AnnotatedCommand, tokens: Sequence[Token]) -> list[_Frame]:
    out = []
    for fr in cmd.frames:
        lu = [i for s, e in fr.lexical_unit for i in _tok_range(tokens, s, e)]
        out.append(
            _Frame(fr.name, _lu_lemma(tokens, lu), lu, [_gold_span(e, tokens, lu) for e in fr.elements])
        )
    return out


def _gold_span(e: AnnotatedElement, tokens: Sequence[Token], lu: Sequence[int]) -> _Span:
    span = _tok_range(tokens, e.start, e.end)
    return _Span(e.type, span, e.text, _marker(tokens, span, lu))


def _pred_frames(pred: Any, tokens: Sequence[Token]) -> list[_Frame]:
    out = []
    for fr in pred.parsed:
        words = fr.lexical_unit.lower().split()
        lu = [t.i for t in tokens if t.lower in words][:1]
        elements = []
        for e in fr.elements:
            span = _tok_range(tokens, e.start, e.end)
            elements.append(_Span(e.type, span, e.text, _marker(tokens, span, lu)))
        out.append(_Frame(fr.frame, _lu_lemma(tokens, lu), lu, elements))
    return out


class _TrainingStats:
    """Counts over the training subcorpora of one held-out split."""

    def __init__(self, commands: Sequence[AnnotatedCommand]) -> None:
        self.lemma_frame: Counter[tuple[str, str]] = Counter()
        self.construction: Counter[tuple[str, str, str]] = Counter()  # lemma, frame, item
        self.unframed: Counter[str] = Counter()  # verb lemmas outside every lexical unit
        self.marker_type: Counter[tuple[str, str, str]] = Counter()  # frame, marker, type
        # frame, word@attachment: in such a frame's sentence, in none of its elements
        self.marker_out: Counter[tuple[str, str]] = Counter()
        # (frame, type, relation): spans that take such a word in / leave one out, where the
        # relation is "dep" (a dependent of a word of the span), "root:dep" (the span's own
        # head word) or "sibling:dep" (a neighbouring phrase of the same verb)
        self.dep_in: Counter[tuple[str, str, str]] = Counter()
        self.dep_out: Counter[tuple[str, str, str]] = Counter()
        for cmd in commands:
            tokens = analyse_cached(cmd.text)
            frames = _gold_frames(cmd, tokens)
            in_lu = {i for f in frames for i in f.lu}
            for t in tokens:
                if t.pos == "VERB" and t.i not in in_lu:
                    self.unframed[t.lemma] += 1
            for f in frames:
                self.lemma_frame[(f.lemma, f.name)] += 1
                for item in f.items(tokens):
                    self.construction[(f.lemma, f.name, item)] += 1
                covered = {i for e in f.elements for i in e.tokens} | set(f.lu)
                for e in f.elements:
                    self.marker_type[(f.name, e.marker, e.type)] += 1
                    inside = set(e.tokens)
                    if not inside:
                        continue
                    deps_in, deps_out = _relations(tokens, inside)
                    for d in deps_in:
                        self.dep_in[(f.name, e.type, d)] += 1
                    for d in deps_out:
                        self.dep_out[(f.name, e.type, d)] += 1
                for word in {_word(t) + _attach(tokens, t.i, f.lu) for t in tokens if t.i not in covered}:
                    self.marker_out[(f.name, word)] += 1


def normalise_commands(commands: Sequence[AnnotatedCommand]) -> list[AnnotatedCommand]:
    """Training-data normalisation to the majority convention of these commands themselves:
    an element is dropped where its word, hanging the same way in the same frame (the
    `marker`, e.g. "you@other" for Taking in "could you go there and take it"), is more often
    left unannotated than annotated in these commands' frames. Scores stay against the official
    annotation; this only changes what the model learns from."""
    st = _TrainingStats(commands)
    annotated: Counter[tuple[str, str]] = Counter()
    for (frame, marker, _type), c in st.marker_type.items():
        annotated[(frame, marker)] += c
    out = []
    for cmd in commands:
        tokens = analyse_cached(cmd.text)
        frames = []
        for fr, gf in zip(cmd.frames, _gold_frames(cmd, tokens), strict=True):
            keep = tuple(
                e
                for e, span in zip(fr.elements, gf.elements, strict=True)
                if st.marker_out[(fr.name, span.marker)] <= annotated[(fr.name, span.marker)]
            )
            frames.append(
                AnnotatedFrame(fr.name, keep, fr.lexical_unit) if len(keep) != len(fr.elements) else fr
            )
        out.append(AnnotatedCommand(cmd.text, tuple(frames), cmd.source, cmd.group, cmd.entities))
    return out


def _relations(tokens: Sequence[Token], inside: set[int]) -> tuple[set[str], set[str]]:
    """The relations (see _TrainingStats) a span takes in and those it leaves out next to it."""
    s, e = min(inside), max(inside) + 1
    roots = sorted(i for i in inside if tokens[i].head not in inside or tokens[i].head == i)
    taken = {f"root:{tokens[roots[0]].dep}"}
    taken |= {f"sibling:{tokens[r].dep}" for r in roots[1:]}
    taken |= {tokens[i].dep for i in inside if i not in roots}
    left = set()
    for t in tokens:
        if t.i in inside:
            continue
        if t.head in inside and t.head != t.i:
            left.add(t.dep)
        elif t.i in (s - 1, e):
            if tokens[roots[0]].head == t.i:
                left.add(f"root:{t.dep}")  # the span leaves out its own head word ("to" of "to X")
            else:
                left.add(f"sibling:{t.dep}")
    return taken, left


def _convention(n_gold: int, n_pred: int) -> str:
    if n_gold == 0:
        return "absent"
    return "majority" if n_gold >= n_pred else "minority"


def _overlap(a: _Span, b: _Span) -> bool:
    return bool(set(a.tokens) & set(b.tokens)) if a.tokens and b.tokens else _norm(a.text) == _norm(b.text)


def _diff_dep(tokens: Sequence[Token], gold: _Span, pred: _Span) -> tuple[str, bool]:
    """The dependency relation at the root of the words the spans disagree on, and whether the
    gold span is the one holding them (it takes them in)."""
    g, p = set(gold.tokens), set(pred.tokens)
    for diff, holder, other, gold_has in ((g - p, g, p, True), (p - g, p, g, False)):
        if diff:
            roots = sorted(i for i in diff if tokens[i].head not in diff or tokens[i].head == i)
            r = tokens[roots[0]]
            if r.head in holder and r.head != r.i:
                return r.dep, gold_has  # a dependent of a word both spans share
            if any(tokens[i].head == r.i for i in other):
                return f"root:{r.dep}", gold_has  # the head word of the shared words
            return f"sibling:{r.dep}", gold_has
    return "?", True


def analyse_errors(
    pairs: Sequence[tuple[AnnotatedCommand, Any]], training: Mapping[str, Sequence[AnnotatedCommand]]
) -> dict[str, Any]:
    """Classify every error of held-out predictions (gold command, ParseResult) and check its
    convention against `training[command.group]` (the commands the model for that subcorpus was
    trained on; the HuRIC ones). Returns counts by category and convention, element FN/FP, the
    ceilings they imply and the events themselves."""
    stats = {g: _TrainingStats(cmds) for g, cmds in training.items()}
    events: list[dict[str, Any]] = []
    gold_total = pred_total = tp = 0
    acc_wrong: dict[int, list[str]] = {}
    for n, (cmd, pred) in enumerate(pairs):
        st = stats[cmd.group]
        tokens = analyse_cached(cmd.text)
        gold, predicted = _gold_frames(cmd, tokens), _pred_frames(pred, tokens)
        gold_total += sum(len(f.elements) for f in gold)
        pred_total += sum(len(f.elements) for f in predicted)
        if {f.name for f in gold} != {f.name for f in predicted}:
            acc_wrong[n] = []
        free = list(range(len(predicted)))
        matched: list[tuple[_Frame, _Frame]] = []
        lost: list[_Frame] = []
        for gf in gold:
            cands = [k for k in free if predicted[k].name == gf.name]
            same_lu = [k for k in cands if set(predicted[k].lu) & set(gf.lu)]
            if cands:
                k = (same_lu or cands)[0]
                free.remove(k)
                matched.append((gf, predicted[k]))
            else:
                lost.append(gf)
        extra = [predicted[k] for k in free]

        def add(
            cat: str,
            frame: str,
            etype: str,
            key: str,
            n_gold: int,
            n_pred: int,
            fn: int,
            fp: int,
            cmd: AnnotatedCommand = cmd,
            n: int = n,
            **kw: Any,
        ) -> None:
            ev = {
                "category": cat,
                "group": cmd.group,
                "text": cmd.text,
                "frame": frame,
                "type": etype,
                "key": key,
                "n_gold": n_gold,
                "n_pred": n_pred,
                "convention": _convention(n_gold, n_pred),
                "fn": fn,
                "fp": fp,
                **kw,
            }
            events.append(ev)
            if cat == "frame set" and n in acc_wrong:
                acc_wrong[n].append(ev["convention"])

        for gf in lost:
            rival = next((p for p in extra if set(p.lu) & set(gf.lu)), None)
            items = gf.items(tokens)
            shape = "+".join(sorted(items))
            # every part of it seen with this verb and frame
            n_gold = min(
                (st.construction[(gf.lemma, gf.name, it)] for it in items),
                default=st.lemma_frame[(gf.lemma, gf.name)],
            )
            n_pred = st.lemma_frame[(gf.lemma, rival.name)] if rival else st.unframed[gf.lemma]
            if rival is not None:
                extra.remove(rival)
            add(
                "frame set",
                gf.name,
                "",
                f"{gf.lemma} -> {gf.name}{{{shape}}} vs {rival.name if rival else 'no frame'}",
                n_gold,
                n_pred,
                len(gf.elements),
                len(rival.elements) if rival else 0,
                gold=gf.name,
                pred=rival.name if rival else "",
                gold_elements=len(gf.elements),
            )
        for pf in extra:
            add(
                "frame set",
                pf.name,
                "",
                f"{pf.lemma} -> no frame vs {pf.name}",
                st.unframed[pf.lemma],
                st.lemma_frame[(pf.lemma, pf.name)],
                0,
                len(pf.elements),
                gold="",
                pred=pf.name,
                gold_elements=0,
            )
        for gf, pf in matched:
            g_left = list(gf.elements)
            p_left = list(pf.elements)
            for ge in list(g_left):
                hit = next(
                    (pe for pe in p_left if pe.type == ge.type and _norm(pe.text) == _norm(ge.text)), None
                )
                if hit is not None:
                    g_left.remove(ge)
                    p_left.remove(hit)
                    tp += 1
            for ge in g_left:
                same = next((pe for pe in p_left if pe.type == ge.type and _overlap(ge, pe)), None)
                if same is not None:
                    p_left.remove(same)
                    dep, gold_has = _diff_dep(tokens, ge, same)
                    key3 = (gf.name, ge.type, dep)
                    n_in, n_out = st.dep_in[key3], st.dep_out[key3]
                    add(
                        "span boundary",
                        gf.name,
                        ge.type,
                        f"{gf.name}.{ge.type} {'takes in' if gold_has else 'leaves out'} {dep}",
                        n_in if gold_has else n_out,
                        n_out if gold_has else n_in,
                        1,
                        1,
                        gold=ge.text,
                        pred=same.text,
                    )
                    continue
                other = next((pe for pe in p_left if _overlap(ge, pe)), None)
                if other is not None:
                    p_left.remove(other)
                    add(
                        "element type",
                        gf.name,
                        ge.type,
                        f"{gf.name} '{ge.marker}' {ge.type} vs {other.type}",
                        st.marker_type[(gf.name, ge.marker, ge.type)],
                        st.marker_type[(gf.name, ge.marker, other.type)],
                        1,
                        1,
                        gold=f"{ge.type}:{ge.text}",
                        pred=f"{other.type}:{other.text}",
                    )
                    continue
                add(
                    "missing element",
                    gf.name,
                    ge.type,
                    f"{gf.name}.{ge.type} '{ge.marker}'",
                    st.marker_type[(gf.name, ge.marker, ge.type)],
                    st.marker_out[(gf.name, ge.marker)],
                    1,
                    0,
                    gold=ge.text,
                    pred="",
                )
            for pe in p_left:
                add(
                    "spurious element",
                    gf.name,
                    pe.type,
                    f"{gf.name}.{pe.type} '{pe.marker}'",
                    st.marker_out[(gf.name, pe.marker)],
                    st.marker_type[(gf.name, pe.marker, pe.type)],
                    0,
                    1,
                    gold="",
                    pred=pe.text,
                )
    counts: dict[str, dict[str, int]] = {}
    for cat in CATEGORIES:
        row = {c: 0 for c in CONVENTIONS}
        for ev in events:
            if ev["category"] == cat:
                row[ev["convention"]] += 1
        row["events"] = sum(row[c] for c in CONVENTIONS)
        row["fn"] = sum(ev["fn"] for ev in events if ev["category"] == cat)
        row["fp"] = sum(ev["fp"] for ev in events if ev["category"] == cat)
        counts[cat] = row
    n = len(pairs)

    def ceiling(fixable: set[str]) -> dict[str, float]:
        t, g, p = tp, gold_total, pred_total
        for ev in events:
            if ev["convention"] in fixable:
                if ev["category"] == "frame set":  # the right frame, its elements assumed right
                    t += ev["gold_elements"]
                    p += ev["gold_elements"] - ev["fp"]
                else:
                    t += ev["fn"]
                    p += ev["fn"] - ev["fp"]
        f1 = 2 * t / (g + p) if g + p else 0.0
        still_wrong = sum(
            1 for convs in acc_wrong.values() if not convs or any(c not in fixable for c in convs)
        )
        return {"acc": round(1 - still_wrong / n, 4) if n else 0.0, "agc_f1": round(f1, 4)}

    prec = tp / pred_total if pred_total else 0.0
    rec = tp / gold_total if gold_total else 0.0
    top: dict[str, list[tuple[str, int]]] = defaultdict(list)
    for cat in CATEGORIES:
        keys = Counter(f"{ev['key']} [{ev['convention']}]" for ev in events if ev["category"] == cat)
        top[cat] = keys.most_common(8)
    return {
        "commands": n,
        "acc": round(1 - len(acc_wrong) / n, 4) if n else 0.0,
        "agc_f1": round(2 * prec * rec / (prec + rec), 4) if prec + rec else 0.0,
        "gold_elements": gold_total,
        "pred_elements": pred_total,
        "tp": tp,
        "counts": counts,
        "ceiling_if_majority_fixed": ceiling({"majority"}),
        "ceiling_if_seen_fixed": ceiling({"majority", "minority"}),
        "top_keys": dict(top),
        "events": events,
    }


def format_errors(analyses: Mapping[str, Mapping[str, Any]]) -> str:
    """Markdown tables of :func:`analyse_errors` results (one per named run)."""
    md = [
        "# Errors on unseen HuRIC subcorpora, by kind and by whether the training subcorpora "
        "annotate the same thing the held-out way",
        "",
        "One event per disagreement with the official annotation (dialogue/nlu/errors.py says how each is "
        "classified and what 'the same thing' is). majority / minority / absent: the four training "
        "subcorpora mostly / sometimes / never annotate it the held-out subcorpus's way.",
    ]
    for name, a in analyses.items():
        md += [
            "",
            f"## {name}: {a['commands']} commands, AcC {a['acc']:.3f}, AgC F1 {a['agc_f1']:.3f} "
            f"({a['tp']} of {a['gold_elements']} gold elements exactly right, {a['pred_elements']} predicted)",
            "",
            "| kind | events | majority | minority | absent | gold elements lost (FN) | wrong ones given (FP) |",
            "|---|---|---|---|---|---|---|",
        ]
        for cat, row in a["counts"].items():
            md.append(
                f"| {cat} | {row['events']} | {row['majority']} | {row['minority']} | {row['absent']} | "
                f"{row['fn']} | {row['fp']} |"
            )
        c1, c2 = a["ceiling_if_majority_fixed"], a["ceiling_if_seen_fixed"]
        md += [
            "",
            f"Ceiling if every 'majority' error were fixed (and nothing broken): AcC {c1['acc']:.3f}, "
            f"AgC F1 {c1['agc_f1']:.3f}; if every error whose convention the training subcorpora hold at all "
            f"(majority or minority) were fixed: AcC {c2['acc']:.3f}, AgC F1 {c2['agc_f1']:.3f}. The 'absent' ones "
            "cannot be learnt from the four other subcorpora.",
            "",
            "| held-out subcorpus | events | majority | minority | absent |",
            "|---|---|---|---|---|",
        ]
        for g in sorted({ev["group"] for ev in a["events"]}):
            evs = [ev for ev in a["events"] if ev["group"] == g]
            conv = Counter(ev["convention"] for ev in evs)
            md.append(f"| {g} | {len(evs)} | {conv['majority']} | {conv['minority']} | {conv['absent']} |")
        md += ["", "Most frequent (key [convention]: events):", ""]
        for cat, keys in a["top_keys"].items():
            if keys:
                md.append(f"- {cat}: " + "; ".join(f"{k}: {v}" for k, v in keys))
    return "\n".join(md)
