"""Training the two-stage CRF frame parser from annotated commands.

Each command is analysed by spaCy (the same analyser the parser uses at run time); HuRIC's
character spans are mapped onto spaCy tokens. Stage 1 learns ``B-<Frame>/I-<Frame>/O`` over
tokens (the lexical units); stage 2 learns ``B-<Element>/I-<Element>/O`` per predicate.
L-BFGS training is deterministic, so the same corpus gives the same model.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .analysis import Token, analyse_cached
from .data import AnnotatedCommand, load_annotated, supplement_commands
from .features import (
    SentenceView,
    argument_features,
    map_points,
    map_relation,
    predicate_features,
    spatial_relations,
)

__all__ = ["MODEL_FORMAT", "TrainingConfig", "predicate_head", "train_parser", "train_parser_on"]

MODEL_FORMAT = 1
PREDICATES_FILE = "predicates.crfsuite"
ARGUMENTS_FILE = "arguments.crfsuite"
META_FILE = "model.json"


@dataclass(frozen=True, kw_only=True)
class TrainingConfig:
    """CRF hyper-parameters (L-BFGS with elastic-net regularisation)."""

    c1: float = 0.05
    c2: float = 0.02
    max_iterations: int = 150
    min_feature_freq: int = 1
    #: learn from the semantic map of each command (where HuRIC gives one): place phrases near
    #: the verb's object vs far from it
    use_map: bool = True
    #: with `use_map`, train on each command with a map a second time without it
    also_without_map: bool = True
    #: stage 2 also sees where each token lies in its phrase's dependency subtree
    #: (features._subtree_features); kept in the model so the parser computes the same
    subtree_features: bool = False
    #: train on dialogue.nlu.errors.normalise_commands of the commands (elements the training
    #: data mostly leaves unannotated are dropped where annotated)
    normalise: bool = False


def _token_range(tokens: Sequence[Token], start: int, end: int) -> list[int]:
    return [t.i for t in tokens if t.idx < end and t.idx + len(t.text) > start]


def predicate_head(tokens: Sequence[Token], lexical_unit: Sequence[int]) -> int:
    """The token of a (multi-token) lexical unit that heads it, preferring verbs ("there are" -> are)."""
    inside = set(lexical_unit)
    roots = [i for i in lexical_unit if tokens[i].head not in inside or tokens[i].head == i]
    verbs = [i for i in roots if tokens[i].pos in ("VERB", "AUX")] or [
        i for i in lexical_unit if tokens[i].pos in ("VERB", "AUX")
    ]
    return (verbs or roots or list(lexical_unit))[0]


@dataclass
class _Instance:
    tokens: list[Token]
    pred_labels: list[str]
    frames: list[tuple[str, list[int], list[str]]]  # frame, lexical-unit tokens, element labels
    spatial: list[str] | None = None  # map relations of place phrases (None: no map)


def _instance(cmd: AnnotatedCommand, *, use_map: bool = True) -> _Instance | None:
    tokens = list(analyse_cached(cmd.text))
    if not tokens:
        return None
    spatial = spatial_relations(tokens, map_points(cmd.entities)) if use_map and cmd.entities else None
    pred_labels = ["O"] * len(tokens)
    frames = []
    for fr in cmd.frames:
        if not fr.lexical_unit:
            continue
        lu = _token_range(tokens, *fr.lexical_unit[0])
        if not lu or any(pred_labels[i] != "O" for i in lu):
            continue
        for k, i in enumerate(lu):
            pred_labels[i] = ("B-" if k == 0 else "I-") + fr.name
        labels = ["O"] * len(tokens)
        for el in fr.elements:
            if el.start is None or el.end is None:
                continue
            span = [i for i in _token_range(tokens, el.start, el.end) if labels[i] == "O"]
            for k, i in enumerate(span):
                labels[i] = ("B-" if k == 0 else "I-") + el.type
        frames.append((fr.name, lu, labels))
    return _Instance(tokens, pred_labels, frames, spatial)


def _train(path: Path, data: Iterable[tuple[list[list[str]], list[str]]], config: TrainingConfig) -> None:
    import pycrfsuite

    trainer = pycrfsuite.Trainer(verbose=False)
    for xseq, yseq in data:
        trainer.append(xseq, yseq)
    trainer.set_params(
        {
            "c1": config.c1,
            "c2": config.c2,
            "max_iterations": config.max_iterations,
            "feature.minfreq": config.min_feature_freq,
            "feature.possible_transitions": True,
        }
    )
    trainer.train(str(path))


def train_parser_on(
    commands: Sequence[AnnotatedCommand],
    out_path: str | Path,
    *,
    seed: int = 0,
    config: TrainingConfig | None = None,
    progress: Callable[[str], None] | None = None,
    decoding: dict[str, Any] | None = None,
) -> Path:
    """Train a model on these commands into directory `out_path`; returns the directory.

    `decoding` (a :class:`~dialogue.nlu.parser.DecodingOptions` as a dict) is stored in the
    model for the parser to use. `seed` is recorded (L-BFGS itself is deterministic; the seed only matters to callers that
    split data).
    """
    config = config or TrainingConfig()
    say = progress or (lambda _msg: None)
    out = Path(out_path)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if config.normalise:
        from .errors import normalise_commands

        commands = normalise_commands(commands)
    instances = [inst for cmd in commands if (inst := _instance(cmd, use_map=config.use_map)) is not None]
    say(f"analysed {len(instances)} commands with spaCy in {time.perf_counter() - t0:.1f} s")
    if config.use_map and config.also_without_map:
        # each command with a map once more without it: the parser also works on text alone
        examples = instances + [
            _Instance(i.tokens, i.pred_labels, i.frames, None) for i in instances if i.spatial
        ]
    else:
        examples = instances
    stage1 = [(predicate_features(inst.tokens, inst.spatial), inst.pred_labels) for inst in examples]
    stage2 = []
    for inst in examples:
        heads = [predicate_head(inst.tokens, lu) for _, lu, _ in inst.frames]
        view = SentenceView(inst.tokens)
        for (frame, lu, labels), head in zip(inst.frames, heads, strict=True):
            feats = argument_features(
                inst.tokens,
                frame=frame,
                predicate=head,
                lexical_unit=lu,
                other_predicates=heads,
                spatial=inst.spatial,
                view=view,
                subtree=config.subtree_features,
            )
            stage2.append((feats, labels))
    t1 = time.perf_counter()
    _train(out / PREDICATES_FILE, stage1, config)
    say(f"stage 1 (predicates): {len(stage1)} sequences, {time.perf_counter() - t1:.1f} s")
    t2 = time.perf_counter()
    _train(out / ARGUMENTS_FILE, stage2, config)
    say(f"stage 2 (frame elements): {len(stage2)} sequences, {time.perf_counter() - t2:.1f} s")
    frame_counts = Counter(f for inst in instances for f, _, _ in inst.frames)
    frame_elements: dict[str, set[str]] = {}
    for inst in instances:
        for frame, _, labels in inst.frames:
            frame_elements.setdefault(frame, set()).update(lab[2:] for lab in labels if lab != "O")
    signatures: dict[str, Counter[str]] = {}
    for inst in instances:
        for frame, _, labels in inst.frames:
            key = "+".join(sorted({lab[2:] for lab in labels if lab != "O"}))
            signatures.setdefault(frame, Counter())[key] += 1
    # per frame, where the map puts the place phrases of its clause ("far": a destination), over
    # the commands that come with a map (the parser weighs candidate frames by it)
    relations: dict[str, Counter[str]] = {}
    for inst in instances:
        if inst.spatial is None:
            continue
        for frame, lu, _ in inst.frames:
            key = map_relation(inst.tokens, inst.spatial, predicate_head(inst.tokens, lu))
            relations.setdefault(frame, Counter())[key] += 1
    meta = {
        "format": MODEL_FORMAT,
        "signatures": {k: dict(sorted(v.items())) for k, v in sorted(signatures.items())},
        "map_relations": {k: dict(sorted(v.items())) for k, v in sorted(relations.items())},
        "frame_lemmas": {
            k: sorted(
                {inst.tokens[i].lemma for inst in instances for f, lu, _ in inst.frames if f == k for i in lu}
            )
            for k in sorted(frame_counts)
        },
        "seed": seed,
        "commands": len(instances),
        "frames": dict(sorted(frame_counts.items())),
        "frame_elements": {k: sorted(v) for k, v in sorted(frame_elements.items())},
        "lexical_units": sorted(
            {inst.tokens[i].lemma for inst in instances for _, lu, _ in inst.frames for i in lu}
        ),
        "config": {
            "c1": config.c1,
            "c2": config.c2,
            "max_iterations": config.max_iterations,
            "min_feature_freq": config.min_feature_freq,
            "use_map": config.use_map,
            "also_without_map": config.also_without_map,
            "subtree_features": config.subtree_features,
            "normalise": config.normalise,
        },
    }
    if decoding is not None:
        meta["decoding"] = dict(decoding)
    (out / META_FILE).write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return out


def train_parser(
    corpus_dirs: Sequence[str | Path],
    out_path: str | Path,
    seed: int = 0,
    *,
    config: TrainingConfig | None = None,
    supplement: bool = True,
    progress: Callable[[str], None] | None = None,
    decoding: dict[str, Any] | None = None,
) -> Path:
    """Train the frame parser on HuRIC directories / JSONL files into directory `out_path`.

    With `supplement`, the packaged supplementary commands (rare frames, questions) are added.
    """
    commands = load_annotated(corpus_dirs)
    if not commands:
        raise ValueError(f"no annotated commands found in {', '.join(map(str, corpus_dirs))}")
    if progress:
        progress(f"read {len(commands)} commands from {', '.join(map(str, corpus_dirs))}")
    if supplement:
        extra = supplement_commands()
        commands = commands + extra
        if progress:
            progress(f"added {len(extra)} supplementary commands")
    return train_parser_on(commands, out_path, seed=seed, config=config, progress=progress, decoding=decoding)
