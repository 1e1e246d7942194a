"""Recognition scores: word error rate (WER) and sentence error rate on normalised text."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from .domain import normalize_text

__all__ = ["ErrorCounts", "score", "word_edits"]


def word_edits(reference: str, hypothesis: str) -> tuple[int, int]:
    """(substitutions + deletions + insertions, reference words) after :func:`normalize_text`."""
    ref, hyp = normalize_text(reference).split(), normalize_text(hypothesis).split()
    prev = list(range(len(hyp) + 1))
    for i, r in enumerate(ref, start=1):
        cur = [i] + [0] * len(hyp)
        for j, h in enumerate(hyp, start=1):
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (r != h))
        prev = cur
    return prev[-1], len(ref)


@dataclass(frozen=True)
class ErrorCounts:
    """Word edits, reference words, wrong sentences, sentences."""

    edits: int
    words: int
    wrong_sentences: int
    sentences: int

    @property
    def wer(self) -> float:
        """Word error rate (edits / reference words; 0 when there are no words)."""
        return self.edits / self.words if self.words else 0.0

    @property
    def ser(self) -> float:
        """Sentence error rate (sentences with any word error / sentences)."""
        return self.wrong_sentences / self.sentences if self.sentences else 0.0


def score(pairs: Iterable[tuple[str, str]]) -> ErrorCounts:
    """Score (reference, hypothesis) pairs."""
    edits = words = wrong = n = 0
    for ref, hyp in pairs:
        e, w = word_edits(ref, hyp)
        edits, words, wrong, n = edits + e, words + w, wrong + (e > 0), n + 1
    return ErrorCounts(edits, words, wrong, n)
