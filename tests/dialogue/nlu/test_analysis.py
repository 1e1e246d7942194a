"""The memoised attribute ruler gives exactly what spaCy's own pipeline gives."""

from __future__ import annotations

from dialogue.nlu import analysis

SENTENCES = [
    "go to the kitchen and bring me a glass of water",
    "take the book on the table to the bedroom",
    "there is a mug on the table",  # "there is": a multi-token pattern of the ruler
    "let's go to the living room",
    "I ain't gonna follow you, gotta go",
    "Where are my glasses?",
    "turn LEFT   slowly please",
    "bring me 2 cups and the red bottle",
]


def _reference(text: str) -> list[tuple[str, ...]]:
    doc = analysis.load_nlp()(text)
    return [(t.text, t.lemma_, t.pos_, t.tag_, t.dep_, str(t.head.i), str(t.morph)) for t in doc]


def _memoised(text: str) -> list[tuple[str, ...]]:
    doc = analysis.load_nlp().make_doc(text)
    for _name, proc in analysis._pipeline():
        doc = proc(doc)
    return [(t.text, t.lemma_, t.pos_, t.tag_, t.dep_, str(t.head.i), str(t.morph)) for t in doc]


def test_memoised_attribute_ruler_matches_spacy() -> None:
    analysis._pipeline()
    assert analysis._RULER is not None and analysis._RULER.usable
    for _ in range(2):  # the second pass runs from the memo
        for text in SENTENCES:
            assert _memoised(text) == _reference(text), text
    assert analysis._RULER._memo
    tokens = analysis.analyse("there are two cups in the kitchen")
    assert [t.pos for t in tokens][:2] == ["PRON", "VERB"] and tokens[2].lemma == "two"
