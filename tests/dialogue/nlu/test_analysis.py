"""The speed-ups of the analysis (memoised attribute ruler and lemmatizer, lean LayerNorm, the
tok2vec, the tagger and the parser's input layer in a few numpy calls) give exactly what spaCy as
it ships gives."""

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
    "Robot!",
    "a",
    "",
    "   ",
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


def test_the_noun_can_at_the_end_of_a_noun_phrase_is_a_noun() -> None:
    """spaCy's small model tags "can" in "the soup can" as a modal; it becomes the head noun
    (HuRIC tags it NN), and a modal with its verb after it stays one."""

    def parse(text: str) -> list[tuple[str, str, str, int]]:
        return [(t.text, t.tag, t.dep, t.head) for t in analysis.analyse(text)]

    assert parse("bring me the soup can") == [
        ("bring", "VB", "ROOT", 0),
        ("me", "PRP", "dative", 0),
        ("the", "DT", "det", 4),
        ("soup", "NN", "compound", 4),
        ("can", "NN", "dobj", 0),
    ]
    tokens = analysis.analyse("where is the tomato soup can")
    assert [(t.tag, t.dep, t.head) for t in tokens[2:]] == [
        ("DT", "det", 5),
        ("NN", "compound", 5),
        ("NN", "compound", 5),
        ("NN", "nsubj", 1),
    ]
    assert [t.chunk for t in tokens[2:]] == ["B", "I", "I", "I"] and tokens[5].pos == "NOUN"
    assert parse("the soup can is on the table")[2] == ("can", "NN", "nsubj", 3)
    assert parse("take the corn can on the kitchen table")[3] == ("can", "NN", "dobj", 0)
    for text in ("the dog can run", "i would like some beer can you grab one", "can you bring it"):
        assert next(t for t in analysis.analyse(text) if t.lower == "can").tag == "MD", text
    assert parse("can you bring me the can")[5] == ("can", "NN", "dobj", 2)


def test_memoised_lemmatizer_matches_spacy() -> None:
    analysis._pipeline()
    lemmatizer = analysis._LEMMATIZER
    assert lemmatizer is not None and lemmatizer.usable
    names = {name: type(proc).__name__ for name, proc in analysis._pipeline()}
    assert names["lemmatizer"] == "_MemoLemmatizer"
    texts = [*SENTENCES, "she was bringing the cups and they went to the kitchens", "I've put it there"]
    for _ in range(2):  # the second pass runs from the memo
        for text in texts:
            assert _memoised(text) == _reference(text), text
    assert lemmatizer._memo
    tokens = analysis.analyse("the glasses were taken to the kitchens")
    assert [t.lemma for t in tokens] == ["the", "glass", "be", "take", "to", "the", "kitchen"]


def test_parser_input_layer_is_bit_identical() -> None:
    import numpy as np
    from thinc.layers.chain import forward as chain_forward

    parser = analysis.load_nlp().get_pipe("parser")
    layer = parser.model.layers[0]
    assert layer._func is analysis._listener_linear_predict
    for text in SENTENCES[:8]:
        doc = analysis.load_nlp().make_doc(text)
        for name, proc in analysis._pipeline():
            if name == "parser":
                break
            doc = proc(doc)
        got, _ = layer._func(layer, [doc], False)
        expected, _ = chain_forward(layer, [doc], False)
        assert got.dtype == expected.dtype and np.array_equal(got, expected), text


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


def test_fast_tok2vec_and_tagger_are_spacy_bit_for_bit() -> None:
    import numpy as np

    analysis._pipeline()
    fast, tagger = analysis._TOK2VEC, analysis._TAGGER
    assert fast is not None and fast.usable and tagger is not None and tagger.usable
    names = {name: type(proc).__name__ for name, proc in analysis._pipeline()}
    assert names["tok2vec"] == "_FastTok2Vec" and names["tagger"] == "_FastTagger"
    nlp = analysis.load_nlp(plain=True)
    long_text = " ".join(["please bring the red mug from the kitchen to the bedroom"] * 40)
    fast._memo.clear()
    for _ in range(2):  # the first pass embeds new tokens, the second takes them from the memo
        for text in [*SENTENCES, long_text]:
            expected = nlp.get_pipe("tok2vec")(nlp.make_doc(text)).tensor
            got = fast(analysis.load_nlp().make_doc(text)).tensor
            assert got.dtype == expected.dtype and got.shape == expected.shape, text
            assert np.array_equal(got, expected), text
    assert fast._memo
    assert analysis.analyse(long_text) == analysis.analyse(long_text, plain=True)
    # a sentence with some tokens in the memo and some not: only the new ones are embedded
    mixed = "please bring the zebra-striped mug from the attic to the bedroom"
    expected = nlp.get_pipe("tok2vec")(nlp.make_doc(mixed)).tensor
    assert np.array_equal(fast(analysis.load_nlp().make_doc(mixed)).tensor, expected)
    # the embedding in numpy is thinc's, row for row
    assert fast._embedding is not None
    doc = analysis.load_nlp().make_doc("Robot!  bring me 2 cups, the RED bottle and a 🍎")
    keys = [tuple(row) for row in doc.to_array(fast._attrs).tolist()]
    assert np.array_equal(fast._embed_rows(keys), fast._embed.predict([doc])[0])
    assert np.array_equal(fast._embed_rows(keys[3:5]), fast._embed.predict([doc])[0][3:5])
    # the encoder computes only the rows the words reach: the same as every row (thinc's way)
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 4, 5, 8, 13, 40):
        X = rng.standard_normal((n, fast._width)).astype(np.float32)
        expected = fast._encode(X)[-1][fast._pad : fast._pad + n]
        assert np.array_equal(fast._encode_words(X), expected), n


def test_fast_components_stand_aside_for_another_architecture() -> None:
    import spacy

    nlp = spacy.blank("en")
    nlp.add_pipe("tok2vec")  # spaCy's default tok2vec: other hash-embedding columns
    tagger = nlp.add_pipe("tagger")  # spaCy's default tagger: its own embedding, no listener
    for tag in ("NN", "VB"):
        tagger.add_label(tag)
    nlp.initialize()
    assert not analysis._FastTok2Vec(nlp.get_pipe("tok2vec")).usable
    assert not analysis._FastTagger(nlp.get_pipe("tagger")).usable
    lemmatizer = nlp.add_pipe("lemmatizer", config={"mode": "lookup", "overwrite": True})
    assert not analysis._MemoLemmatizer(lemmatizer).usable  # it would overwrite the ruler's lemmas
