"""A keyword baseline: verb lexicon -> frame, prepositions -> frame elements.

It exists to be beaten: the evaluator scores it beside the CRF parser. It uses the same spaCy
lemmas, so the comparison is about the model, not the analyser.
"""

from __future__ import annotations

from .analysis import Token, analyse, semantic_head, span_text
from .lexicon import PREPOSITION_ROLES, frames_for_lemma
from .parser import NO_COMMAND, ParsedElement, ParsedFrame, ParseResult, _clean

__all__ = ["KeywordParser"]

#: The element that the first noun phrase after the verb fills, per frame.
_OBJECT_ROLE = {
    "Bringing": "Theme",
    "Taking": "Theme",
    "Placing": "Theme",
    "Giving": "Theme",
    "Releasing": "Theme",
    "Locating": "Sought_entity",
    "Cotheme": "Cotheme",
    "Change_operational_state": "Device",
    "Closure": "Containing_object",
    "Inspecting": "Ground",
    "Being_located": "Theme",
    "Being_in_category": "Item",
    "Motion": "Goal",
    "Arriving": "Goal",
    "Attaching": "Item",
    "Perception_active": "Phenomenon",
    "Manipulation": "Entity",
    "Change_direction": "Direction",
}
_RECIPIENT_ROLE = {"Bringing": "Beneficiary", "Giving": "Recipient"}
_PRONOUNS = {"me", "us", "him", "her", "them"}


def _choose_frame(tokens: list[Token], i: int, end: int) -> str | None:
    tok = tokens[i]
    frames = frames_for_lemma(tok.lemma)
    if not frames:
        return None
    words = {t.lower for t in tokens[i + 1 : end]}
    if tok.lemma == "be":
        return "Being_located" if (i > 0 and tokens[i - 1].lower == "there") or "where" in words else None
    if tok.lemma == "turn":
        if words & {"on", "off"}:
            return "Change_operational_state"
        return "Change_direction"
    if tok.lemma in ("take", "get") and words & {"to", "me", "here"}:
        return "Bringing"
    if tok.lemma in ("take", "get"):
        return "Taking"
    if tok.lemma == "look":
        return "Locating" if "for" in words else "Perception_active"
    return frames[0]


class KeywordParser:
    """Lexicon + preposition rules; same `parse(text) -> ParseResult` API as FrameParser."""

    def parse(self, text: str) -> ParseResult:
        """Parse one command with keyword rules. Never raises on input."""
        clean, truncated, reason = _clean(text)
        if reason is not None:
            return ParseResult(text=clean, reason=reason, truncated=truncated)
        tokens = analyse(clean)
        preds = [
            t.i for t in tokens if t.pos in ("VERB", "AUX") and frames_for_lemma(t.lemma) and t.dep != "aux"
        ]
        frames: list[ParsedFrame] = []
        for k, i in enumerate(preds):
            end = preds[k + 1] if k + 1 < len(preds) else len(tokens)
            if end > i + 1 and tokens[end - 1].lower in ("and", "then"):
                end -= 1
            frame = _choose_frame(tokens, i, end)
            if frame is None:
                continue
            frames.append(ParsedFrame(frame, tokens[i].text, self._elements(tokens, frame, i, end), 1.0))
        if not frames:
            return ParseResult(text=clean, tokens=tuple(t.text for t in tokens), reason=NO_COMMAND)
        return ParseResult(
            text=clean,
            frames=tuple(f.to_command_frame() for f in frames),
            tokens=tuple(t.text for t in tokens),
            parsed=tuple(frames),
            truncated=truncated,
        )

    @staticmethod
    def _elements(tokens: list[Token], frame: str, i: int, end: int) -> tuple[ParsedElement, ...]:
        # cut the region after the verb into chunks at prepositions
        chunks: list[tuple[str | None, int, int]] = []
        start = i + 1
        for j in range(i + 1, end):
            if tokens[j].lower in PREPOSITION_ROLES and j > start:
                chunks.append((None, start, j))
                start = j
            elif tokens[j].pos == "PUNCT" or tokens[j].lower in ("and", "please"):
                if j > start:
                    chunks.append((None, start, j))
                start = j + 1
        if end > start:
            chunks.append((None, start, end))
        out: list[ParsedElement] = []
        seen: set[str] = set()
        for _, s, e in chunks:
            first = tokens[s].lower
            if first in ("on", "off") and frame == "Change_operational_state":
                role = "Operational_state"
                e = s + 1
            elif first in PREPOSITION_ROLES:
                role = PREPOSITION_ROLES[first]
                if role == "Beneficiary" and frame != "Bringing":
                    role = "Sought_entity" if frame == "Locating" else "Goal"
            elif first in _PRONOUNS and frame in _RECIPIENT_ROLE and e == s + 1:
                role = _RECIPIENT_ROLE[frame]
            else:
                role = _OBJECT_ROLE.get(frame, "Theme")
            if role in seen:
                continue
            seen.add(role)
            h = semantic_head(tokens, s, e)
            text = span_text(tokens, s, e)
            out.append(
                ParsedElement(
                    role, text, tokens[s].idx, tokens[e - 1].idx + len(tokens[e - 1].text), tokens[h].text
                )
            )
        return tuple(out)
