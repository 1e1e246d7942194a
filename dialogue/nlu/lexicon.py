"""A small verb lexicon of the 18 HuRIC frames (FrameNet lexical units, robot domain).

The CRF uses it as one feature among many (so a verb it never saw in training but that the
lexicon knows, e.g. "fetch", still points to Bringing); the keyword baseline uses it alone.
"""

from __future__ import annotations

__all__ = ["FRAME_LEXICON", "PREPOSITION_ROLES", "frames_for_lemma"]

#: Frame -> lemmas that may evoke it (ambiguous verbs appear under several frames).
FRAME_LEXICON: dict[str, tuple[str, ...]] = {
    "Bringing": ("bring", "fetch", "carry", "deliver", "get", "take", "transport", "convey", "haul"),
    "Motion": ("go", "move", "drive", "walk", "come", "head", "proceed", "navigate", "travel", "run", "roll"),
    "Locating": ("find", "search", "look", "locate", "seek", "discover", "spot", "detect"),
    "Taking": ("take", "grab", "pick", "get", "catch", "remove", "grasp", "seize", "collect", "lift"),
    "Placing": ("put", "place", "hang", "set", "lay", "leave", "store", "position", "stick"),
    "Change_operational_state": (
        "turn",
        "switch",
        "start",
        "stop",
        "shut",
        "restart",
        "activate",
        "deactivate",
        "power",
    ),
    "Cotheme": ("follow", "accompany", "escort", "guide", "lead", "chase"),
    "Being_located": ("be", "lie", "sit", "stand", "stay"),
    "Inspecting": ("check", "inspect", "control", "examine", "verify", "monitor", "scan", "watch"),
    "Closure": ("open", "close", "shut", "lower", "raise", "unlock", "lock", "seal"),
    "Arriving": ("enter", "arrive", "reach", "approach", "return"),
    "Attaching": ("connect", "disconnect", "attach", "detach", "plug", "unplug", "tie", "fasten"),
    "Being_in_category": ("be",),
    "Giving": ("give", "pass", "hand", "offer", "provide"),
    "Change_direction": ("turn", "veer", "rotate", "spin"),
    "Releasing": ("release", "drop", "let", "free"),
    "Perception_active": ("look", "watch", "observe", "listen", "see"),
    "Manipulation": (
        "push",
        "pull",
        "press",
        "touch",
        "squeeze",
        "shake",
        "rub",
        "wipe",
        "hold",
        "grip",
        "stir",
    ),
}

_BY_LEMMA: dict[str, tuple[str, ...]] = {}
for _frame, _lemmas in FRAME_LEXICON.items():
    for _lemma in _lemmas:
        _BY_LEMMA[_lemma] = (*_BY_LEMMA.get(_lemma, ()), _frame)


def frames_for_lemma(lemma: str) -> tuple[str, ...]:
    """The frames a lemma may evoke, most frequent first ("take" -> Bringing, Taking)."""
    return _BY_LEMMA.get(lemma.lower(), ())


#: Preposition -> frame element it usually introduces, per frame (for the keyword baseline).
PREPOSITION_ROLES: dict[str, str] = {
    "to": "Goal",
    "into": "Goal",
    "in": "Goal",
    "on": "Goal",
    "onto": "Goal",
    "near": "Goal",
    "inside": "Goal",
    "towards": "Goal",
    "toward": "Goal",
    "from": "Source",
    "off": "Source",
    "out": "Source",
    "for": "Beneficiary",
}
