"""Scoring frame parsers the HuRIC way.

- AcC: the command's set of frame names is exactly right.
- AgC F1: micro F1 over (frame, element type, span text) triples; spans compared case- and
  whitespace-insensitively. The lenient AgC counts a gold element as found when a predicted
  element of the same frame and type covers its semantic head (HuRIC's `semanticHead`).
- exact: every frame with every element exactly right.

:func:`cross_validate` (stratified k-fold, seeded) and :func:`leave_one_group_out` (train on
four HuRIC subcorpora, test on the fifth) train a fresh model per fold on the training part
only, so every score is measured on commands the model never saw.
"""

from __future__ import annotations

import random
import tempfile
import time
from collections import Counter, defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from .analysis import analyse_cached, semantic_head
from .data import AnnotatedCommand, load_annotated, supplement_commands
from .parser import DecodingOptions, FrameParser, ParseResult
from .training import TrainingConfig, train_parser_on

__all__ = [
    "CONFIG_GRID",
    "DECODING_GRID",
    "Report",
    "bootstrap_interval",
    "cross_validate",
    "evaluate_parser",
    "leave_one_group_out",
    "load_annotated",
    "make_parser",
    "score",
    "select_config",
    "select_config_and_decoding",
    "stratified_folds",
]


class Parser(Protocol):
    """Anything with `parse(text) -> ParseResult` (FrameParser, KeywordParser)."""

    def parse(self, text: str) -> ParseResult: ...


def _norm(text: str) -> str:
    return " ".join(text.lower().strip(" .,;:!?\"'").split())


def _gold_head(cmd: AnnotatedCommand, start: int | None, end: int | None, given: int | None) -> int | None:
    """Character offset of a gold element's semantic head (HuRIC's, else computed with spaCy)."""
    if given is not None:
        return given
    if start is None or end is None:
        return None
    tokens = list(analyse_cached(cmd.text))
    inside = [t.i for t in tokens if t.idx < end and t.idx + len(t.text) > start]
    if not inside:
        return None
    return tokens[semantic_head(tokens, inside[0], inside[-1] + 1)].idx


def _head_matches(gold: AnnotatedCommand, pred: ParseResult) -> int:
    """Gold elements whose semantic head lies inside a predicted span of the same frame and type."""
    free = [(f.frame, e.type, e.start, e.end) for f in pred.parsed for e in f.elements]
    hits = 0
    for f in gold.frames:
        for e in f.elements:
            pos = _gold_head(gold, e.start, e.end, e.head_start)
            if pos is None:
                continue
            for k, (frame, etype, s, t) in enumerate(free):
                if frame == f.name and etype == e.type and s <= pos < t:
                    hits += 1
                    del free[k]
                    break
    return hits


@dataclass
class _Counts:
    gold: int = 0
    pred: int = 0
    tp: int = 0
    head_tp: int = 0
    frames_gold: int = 0
    frames_pred: int = 0
    frames_tp: int = 0

    def add(self, other: _Counts) -> None:
        for name in self.__dataclass_fields__:
            setattr(self, name, getattr(self, name) + getattr(other, name))


def _f1(tp: int, gold: int, pred: int) -> tuple[float, float, float]:
    p = tp / pred if pred else 0.0
    r = tp / gold if gold else 0.0
    return p, r, (2 * p * r / (p + r) if p + r else 0.0)


@dataclass
class Report:
    """Scores of one evaluation; `groups` holds per-fold or per-subcorpus reports."""

    n: int = 0
    acc: float = 0.0
    agc_precision: float = 0.0
    agc_recall: float = 0.0
    agc_f1: float = 0.0
    agc_head_f1: float = 0.0
    exact: float = 0.0
    per_frame: dict[str, dict[str, float]] = field(default_factory=dict)
    groups: dict[str, Report] = field(default_factory=dict)
    parse_ms: float = 0.0
    errors: list[dict[str, Any]] = field(default_factory=list)
    predictions: list[ParseResult] = field(default_factory=list, repr=False)
    selection: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: acc, agc_f1, agc_head_f1, exact, n, precision/recall, per_frame, groups."""
        out: dict[str, Any] = {
            "acc": round(self.acc, 4),
            "agc_f1": round(self.agc_f1, 4),
            "agc_head_f1": round(self.agc_head_f1, 4),
            "exact": round(self.exact, 4),
            "n": self.n,
            "agc_precision": round(self.agc_precision, 4),
            "agc_recall": round(self.agc_recall, 4),
            "parse_ms": round(self.parse_ms, 3),
            "per_frame": self.per_frame,
        }
        if self.selection:
            out["selection"] = self.selection
        if self.groups:
            out["groups"] = {
                k: {kk: vv for kk, vv in v.to_dict().items() if kk != "per_frame"}
                for k, v in self.groups.items()
            }
        return out

    def format_table(self) -> str:
        """A human-readable summary and per-frame table."""
        lines = [
            f"commands {self.n}   AcC {self.acc:.3f}   AgC F1 {self.agc_f1:.3f} "
            f"(P {self.agc_precision:.3f} R {self.agc_recall:.3f})   AgC head F1 {self.agc_head_f1:.3f}   "
            f"exact {self.exact:.3f}   parse {self.parse_ms:.2f} ms/command",
        ]
        if self.groups:
            lines.append("")
            lines.append(f"{'group':<14}{'n':>5}{'AcC':>8}{'AgC F1':>8}{'head F1':>9}{'exact':>8}")
            for name, g in self.groups.items():
                lines.append(
                    f"{name:<14}{g.n:>5}{g.acc:>8.3f}{g.agc_f1:>8.3f}{g.agc_head_f1:>9.3f}{g.exact:>8.3f}"
                )
        for name, sel in self.selection.items():
            inner = ", ".join(
                f"c1={r['c1']} c2={r['c2']}{_decoding_text(r.get('decoding'))}: {r['acc']:.3f}/{r['agc_f1']:.3f}"
                for r in sel["inner"]
            )
            lines.append(
                f"{name}: chose c1={sel['config']['c1']} c2={sel['config']['c2']}"
                f"{_decoding_text(sel.get('decoding'))} (inner AcC/AgC {inner})"
            )
        lines.append("")
        lines.append(f"{'frame':<26}{'gold':>6}{'pred':>6}{'frame F1':>10}{'AgC F1':>8}")
        for name, row in sorted(self.per_frame.items(), key=lambda kv: -kv[1]["gold"]):
            lines.append(
                f"{name:<26}{int(row['gold']):>6}{int(row['pred']):>6}{row['frame_f1']:>10.3f}{row['agc_f1']:>8.3f}"
            )
        return "\n".join(lines)


def _decoding_text(decoding: dict[str, Any] | None) -> str:
    if not decoding:
        return ""
    return " " + " ".join(f"{k}={v}" for k, v in decoding.items())


def _triples(gold: AnnotatedCommand, pred: ParseResult) -> tuple[Counter[Any], Counter[Any]]:
    """The (frame, element type, span) triples of the gold command and of the prediction."""
    g = Counter((f.name, e.type, _norm(e.text)) for f in gold.frames for e in f.elements)
    p = Counter((f.frame, k, _norm(v)) for f in pred.frames for k, v in f.items)
    return g, p


def bootstrap_interval(
    pairs: Sequence[tuple[AnnotatedCommand, ParseResult]],
    *,
    reps: int = 2000,
    level: float = 0.95,
    seed: int = 0,
) -> dict[str, list[float]]:
    """Percentile-bootstrap intervals of AcC and AgC F1 over commands (the commands resampled
    with replacement `reps` times): how far the scores of this many commands could move with
    another sample of the same kind. Keys "acc", "agc_f1": [low, high]."""
    import numpy as np

    rows = []
    for gold, pred in pairs:
        g, p = _triples(gold, pred)
        right = {f.name for f in gold.frames} == {f.frame for f in pred.frames}
        rows.append((right, sum((g & p).values()), sum(g.values()), sum(p.values())))
    if not rows:
        return {"acc": [0.0, 0.0], "agc_f1": [0.0, 0.0]}
    counts = np.array(rows, dtype=float)
    picks = np.random.default_rng(seed).integers(0, len(rows), size=(reps, len(rows)))
    sums = counts[picks].sum(axis=1)  # (reps, 4)
    acc = sums[:, 0] / len(rows)
    f1 = np.divide(
        2 * sums[:, 1], sums[:, 2] + sums[:, 3], out=np.zeros(reps), where=sums[:, 2] + sums[:, 3] > 0
    )
    q = [(1 - level) / 2 * 100, (1 + level) / 2 * 100]
    return {
        "acc": [round(float(v), 4) for v in np.percentile(acc, q)],
        "agc_f1": [round(float(v), 4) for v in np.percentile(f1, q)],
    }


def score(pairs: Sequence[tuple[AnnotatedCommand, ParseResult]], *, parse_ms: float = 0.0) -> Report:
    """Score predictions against gold commands."""
    total = _Counts()
    per_frame: dict[str, _Counts] = defaultdict(_Counts)
    acc = exact = 0
    errors = []
    for gold, pred in pairs:
        gold_frames = {f.name for f in gold.frames}
        pred_frames = {f.frame for f in pred.frames}
        acc += gold_frames == pred_frames
        g_exact = Counter(
            (f.name, frozenset((e.type, _norm(e.text)) for e in f.elements)) for f in gold.frames
        )
        p_exact = Counter((f.frame, frozenset((k, _norm(v)) for k, v in f.items)) for f in pred.frames)
        exact += g_exact == p_exact
        if g_exact != p_exact:
            errors.append(
                {
                    "text": gold.text,
                    "gold": [f.to_command_frame().to_cfr() for f in gold.frames],
                    "pred": pred.cfr,
                }
            )
        g_triples, p_triples = _triples(gold, pred)
        for name in gold_frames | pred_frames:
            c = per_frame[name]
            c.frames_gold += sum(1 for f in gold.frames if f.name == name)
            c.frames_pred += sum(1 for f in pred.frames if f.frame == name)
            c.frames_tp += min(
                sum(1 for f in gold.frames if f.name == name), sum(1 for f in pred.frames if f.frame == name)
            )
            g = Counter({k: v for k, v in g_triples.items() if k[0] == name})
            p = Counter({k: v for k, v in p_triples.items() if k[0] == name})
            c.gold += sum(g.values())
            c.pred += sum(p.values())
            c.tp += sum((g & p).values())
        total.gold += sum(g_triples.values())
        total.pred += sum(p_triples.values())
        total.tp += sum((g_triples & p_triples).values())
        total.head_tp += _head_matches(gold, pred)
    n = len(pairs)
    prec, rec, f1 = _f1(total.tp, total.gold, total.pred)
    table = {}
    for name, c in per_frame.items():
        table[name] = {
            "gold": c.frames_gold,
            "pred": c.frames_pred,
            "frame_f1": round(_f1(c.frames_tp, c.frames_gold, c.frames_pred)[2], 4),
            "agc_f1": round(_f1(c.tp, c.gold, c.pred)[2], 4),
        }
    return Report(
        n=n,
        acc=acc / n if n else 0.0,
        agc_precision=prec,
        agc_recall=rec,
        agc_f1=f1,
        agc_head_f1=_f1(total.head_tp, total.gold, total.pred)[2],
        exact=exact / n if n else 0.0,
        per_frame=table,
        parse_ms=parse_ms,
        errors=errors,
    )


def make_parser(model: str | Path | None = None, *, baseline: bool = False) -> Parser:
    """The CRF parser from `model` (default: shipped), or the keyword baseline."""
    if baseline:
        from .baseline import KeywordParser

        return KeywordParser()
    return FrameParser.load(model)


def _parse(parser: Parser, cmd: AnnotatedCommand, use_map: bool, *, memoised: bool = False) -> ParseResult:
    if isinstance(parser, FrameParser):
        entities = cmd.entities if use_map and cmd.entities else None
        return parser.parse(cmd.text, entities, memoised=memoised)
    return parser.parse(cmd.text)


def evaluate_parser(parser: Parser, commands: Sequence[AnnotatedCommand], *, use_map: bool = True) -> Report:
    """Parse every command's text (with its semantic map where it has one and `use_map`) and
    score the result; records mean parse time."""
    parser.parse("warm up")  # loads spaCy outside the timing
    t0 = time.perf_counter()
    preds = [_parse(parser, c, use_map) for c in commands]
    ms = (time.perf_counter() - t0) * 1000 / max(len(commands), 1)
    report = score(list(zip(commands, preds, strict=True)), parse_ms=ms)
    report.predictions = preds
    return report


def stratified_folds(commands: Sequence[AnnotatedCommand], folds: int, seed: int = 0) -> list[list[int]]:
    """Indices of `folds` folds, stratified on the command's sorted frame set, seeded shuffle."""
    if folds < 2:
        raise ValueError("folds must be >= 2")
    strata: dict[str, list[int]] = defaultdict(list)
    for i, c in enumerate(commands):
        strata["+".join(sorted(f.name for f in c.frames))].append(i)
    rng = random.Random(seed)
    out: list[list[int]] = [[] for _ in range(folds)]
    k = 0
    for key in sorted(strata):
        idx = strata[key]
        rng.shuffle(idx)
        for i in idx:
            out[k % folds].append(i)
            k += 1
    return [sorted(f) for f in out]


def _held_out(
    commands: Sequence[AnnotatedCommand],
    splits: dict[str, list[int]],
    *,
    baseline: bool,
    seed: int,
    config: TrainingConfig | None,
    supplement: bool,
    progress: Callable[[str], None] | None,
    use_map: bool = True,
    grid: Sequence[TrainingConfig] = (),
    decodings: Sequence[DecodingOptions] = (),
) -> Report:
    say = progress or (lambda _m: None)
    extra = supplement_commands() if supplement and not baseline else []
    pairs: list[tuple[AnnotatedCommand, ParseResult]] = []
    groups: dict[str, Report] = {}
    chosen: dict[str, Any] = {}
    total_ms = 0.0
    with tempfile.TemporaryDirectory(prefix="hri-nlu-") as tmp:
        for name, test_idx in splits.items():
            test_set = set(test_idx)
            train = [c for i, c in enumerate(commands) if i not in test_set] + extra
            test = [commands[i] for i in test_idx]
            fold_config = config
            fold_decoding: DecodingOptions | None = None
            if grid and not baseline:
                inner = [c for i, c in enumerate(commands) if i not in test_set]
                fold_config, fold_decoding, table = select_config_and_decoding(
                    inner, grid, decodings=decodings, extra=extra, use_map=use_map
                )
                chosen[name] = {
                    "config": _config_dict(fold_config),
                    "decoding": fold_decoding.to_dict(),
                    "inner": table,
                }
                say(f"{name}: inner CV chose c1={fold_config.c1} c2={fold_config.c2} {fold_decoding}")
            if baseline:
                parser: Parser = make_parser(baseline=True)
            else:
                parser = FrameParser.load(
                    train_parser_on(train, Path(tmp) / name, seed=seed, config=fold_config),
                    decoding=fold_decoding,
                )
            rep = evaluate_parser(parser, test, use_map=use_map)
            groups[name] = rep
            total_ms += rep.parse_ms * len(test)
            pairs.extend(zip(test, rep.predictions, strict=True))
            say(f"{name}: train {len(train)}, test {len(test)}: AcC {rep.acc:.3f} AgC F1 {rep.agc_f1:.3f}")
    report = score(pairs, parse_ms=total_ms / max(len(pairs), 1))
    report.groups = groups
    report.selection = chosen
    return report


#: The CRF regularisation grid searched by inner cross-validation (`--tune`).
CONFIG_GRID: tuple[TrainingConfig, ...] = (
    TrainingConfig(c1=0.05, c2=0.02),  # the default
    TrainingConfig(c1=0.15, c2=0.01),  # sparser
    TrainingConfig(c1=0.02, c2=0.08),  # denser, smoother
)


def _config_dict(config: TrainingConfig) -> dict[str, float]:
    return {"c1": config.c1, "c2": config.c2}


#: Parse-time options searched with each config of the grid (cheap: no retraining). The
#: first is the parser's default. (signature_weight 2.0 was dropped when map_weight came in: it
#: had the worst inner scores in every earlier run.)
DECODING_GRID: tuple[DecodingOptions, ...] = tuple(
    DecodingOptions(
        cut_loose_ends=cut, signature_weight=w, candidate_marginal=m, verb_marginal=v, map_weight=mw
    )
    for mw in (0.0, 1.0, 2.0)
    for v in (0.0, 0.3, 0.15)
    for cut in (False, True)
    for w in (1.0, 0.5)
    for m in (0.05, 0.01, 0.001)
)


def select_config(
    commands: Sequence[AnnotatedCommand],
    grid: Sequence[TrainingConfig],
    *,
    extra: Sequence[AnnotatedCommand] = (),
    use_map: bool = True,
) -> tuple[TrainingConfig, list[dict[str, Any]]]:
    """The config of `grid` with the best mean of AcC and AgC F1 under leave-one-subcorpus-out
    (or 4-fold when the commands come from one subcorpus) within `commands` only, with the
    default decoding; see :func:`select_config_and_decoding`."""
    config, _, table = select_config_and_decoding(commands, grid, extra=extra, use_map=use_map)
    return config, table


def select_config_and_decoding(
    commands: Sequence[AnnotatedCommand],
    grid: Sequence[TrainingConfig],
    *,
    decodings: Sequence[DecodingOptions] = (),
    extra: Sequence[AnnotatedCommand] = (),
    use_map: bool = True,
) -> tuple[TrainingConfig, DecodingOptions, list[dict[str, Any]]]:
    """The (config, decoding) pair with the best mean of AcC and AgC F1 under
    leave-one-subcorpus-out (or 4-fold when the commands come from one subcorpus) within
    `commands` only; `extra` joins every training part. Each config is trained once per split
    and its models parse with every decoding of `decodings` (default: the parser's default
    only). Returns the pair and the table of inner scores."""
    decodings = list(decodings) or [DecodingOptions()]
    groups: dict[str, list[int]] = defaultdict(list)
    for i, c in enumerate(commands):
        groups[c.group or "?"].append(i)
    splits = list(groups.values()) if len(groups) >= 2 else stratified_folds(commands, 4, 0)
    table = []
    best: tuple[float, TrainingConfig, DecodingOptions] | None = None
    with tempfile.TemporaryDirectory(prefix="hri-nlu-inner-") as tmp:
        for k, config in enumerate(grid):
            pairs: list[list[tuple[AnnotatedCommand, ParseResult]]] = [[] for _ in decodings]
            for j, test_idx in enumerate(splits):
                held = set(test_idx)
                train = [c for i, c in enumerate(commands) if i not in held] + list(extra)
                model = train_parser_on(train, Path(tmp) / f"{k}-{j}", config=config)
                test = [commands[i] for i in test_idx]
                parser = FrameParser.load(model)
                for d, decoding in enumerate(decodings):
                    parser.decoding = decoding  # read at parse time: one load serves every option
                    preds = [_parse(parser, c, use_map, memoised=True) for c in test]
                    pairs[d].extend(zip(test, preds, strict=True))
            for d, decoding in enumerate(decodings):
                rep = score(pairs[d])
                fit = (rep.acc + rep.agc_f1) / 2
                row: dict[str, Any] = {
                    **_config_dict(config),
                    "acc": round(rep.acc, 4),
                    "agc_f1": round(rep.agc_f1, 4),
                }
                if len(decodings) > 1:
                    row["decoding"] = decoding.to_dict()
                table.append(row)
                if best is None or fit > best[0] + 1e-9:
                    best = (fit, config, decoding)
    assert best is not None
    return best[1], best[2], table


def cross_validate(
    commands: Sequence[AnnotatedCommand],
    *,
    folds: int = 5,
    seed: int = 0,
    baseline: bool = False,
    config: TrainingConfig | None = None,
    supplement: bool = True,
    progress: Callable[[str], None] | None = None,
    use_map: bool = True,
    grid: Sequence[TrainingConfig] = (),
    decodings: Sequence[DecodingOptions] = (),
) -> Report:
    """Stratified k-fold cross-validation; the pooled report has one group per fold.

    With `supplement`, the packaged supplementary commands join every training part.
    """
    splits = {f"fold{k + 1}": idx for k, idx in enumerate(stratified_folds(commands, folds, seed))}
    return _held_out(
        commands,
        splits,
        baseline=baseline,
        seed=seed,
        config=config,
        supplement=supplement,
        progress=progress,
        use_map=use_map,
        grid=grid,
        decodings=decodings,
    )


def leave_one_group_out(
    commands: Sequence[AnnotatedCommand],
    *,
    baseline: bool = False,
    seed: int = 0,
    config: TrainingConfig | None = None,
    supplement: bool = True,
    progress: Callable[[str], None] | None = None,
    use_map: bool = True,
    grid: Sequence[TrainingConfig] = (),
    decodings: Sequence[DecodingOptions] = (),
) -> Report:
    """Train on all subcorpora but one, test on it, for each subcorpus (`AnnotatedCommand.group`).

    With `supplement`, the packaged supplementary commands join every training part.
    """
    splits: dict[str, list[int]] = defaultdict(list)
    for i, c in enumerate(commands):
        splits[c.group or "?"].append(i)
    if len(splits) < 2:
        raise ValueError("leave-one-subcorpus-out needs commands from at least two subcorpora")
    return _held_out(
        commands,
        dict(sorted(splits.items())),
        baseline=baseline,
        seed=seed,
        config=config,
        supplement=supplement,
        progress=progress,
        use_map=use_map,
        grid=grid,
        decodings=decodings,
    )
