"""The speed-ups of the analysis (memoised attribute ruler, lean LayerNorm) give exactly what
spaCy as it ships gives."""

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
    doc = analysis.load_nlp(plain=True)(text)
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
    assert analysis.analyse("put the mug on the table") == analysis.analyse(
        "put the mug on the table", plain=True
    )
    tokens = analysis.analyse("there are two cups in the kitchen")
    assert [t.pos for t in tokens][:2] == ["PRON", "VERB"] and tokens[2].lemma == "two"


def test_fast_layernorm_is_bit_identical() -> None:
    import numpy as np
    from thinc.api import LayerNorm

    layer = LayerNorm(nI=96)
    rng = np.random.default_rng(0)
    layer.initialize(X=rng.standard_normal((4, 96)).astype("f"))
    layer.set_param("G", rng.standard_normal(96).astype("f"))
    layer.set_param("b", rng.standard_normal(96).astype("f"))
    for rows in (1, 7, 31):
        X = (rng.standard_normal((rows, 96)) * 3 + 1).astype("f")
        expected, _ = layer(X, is_train=True)  # thinc's forward
        got, _ = analysis._layernorm_predict(layer, X, False)
        assert got.dtype == expected.dtype and np.array_equal(got, expected)
    # and the pipeline's layers use it
    tok2vec = analysis.load_nlp().get_pipe("tok2vec").model
    norms = [n for n in tok2vec.walk() if n.name == "layernorm"]
    assert norms and all(n._func is analysis._layernorm_predict for n in norms)
