"""Parse-time options: span cutting at loose adverbials / coordinations, verbs the tagger's best
sequence missed, kept in the model."""

from __future__ import annotations

from pathlib import Path

from dialogue.nlu import FrameParser
from dialogue.nlu.analysis import analyse
from dialogue.nlu.parser import DecodingOptions, _cut_loose_ends


def _cut(text: str, start: int, end: int) -> str:
    tokens = analyse(text)
    s, e = _cut_loose_ends(tokens, start, end)
    return " ".join(t.text for t in tokens[s:e])


def test_cut_loose_ends() -> None:
    assert _cut("follow me slowly", 1, 3) == "me"
    assert _cut("go to the kitchen and then in the bathroom", 1, 9) == "to the kitchen"
    assert _cut("go quickly to the corner", 1, 5) == "to the corner"
    # one subtree: nothing to cut
    assert _cut("bring me the mug on the table", 2, 7) == "the mug on the table"
    assert _cut("follow me very fast", 2, 4) == "very fast"


def test_options_round_trip_and_override() -> None:
    opts = DecodingOptions(
        cut_loose_ends=True, signature_weight=2.0, candidate_marginal=0.01, verb_marginal=0.2, map_weight=1.5
    )
    assert DecodingOptions.from_dict(opts.to_dict()) == opts
    assert DecodingOptions.from_dict(None) == DecodingOptions()
    assert DecodingOptions.from_dict({"cut_loose_ends": True}) == DecodingOptions(cut_loose_ends=True)
    shipped = FrameParser.load()
    assert shipped.decoding == DecodingOptions.from_dict(shipped.meta.get("decoding"))
    plain = FrameParser.load(decoding=DecodingOptions())
    assert plain.decoding == DecodingOptions()
    text = "go to the kitchen and then in the bathroom"
    cut = FrameParser.load(decoding=DecodingOptions(cut_loose_ends=True)).parse(text)
    goals = [e for f in cut.parsed for e in f.elements if e.type == "Goal"]
    assert goals and all("and then" not in e.text for e in goals)


def test_verb_marginal_recovers_a_run_on_command() -> None:
    """Spoken commands come without punctuation: the tagger's best sequence can miss the verb of
    "i lost my keys find them please"; with `verb_marginal` the frame the CRF still gives some
    probability there is decoded. Verbs that evoke no frame are never added."""
    text = "i lost my keys find them please"
    off = FrameParser.load(decoding=DecodingOptions(verb_marginal=0.0)).parse(text)
    on = FrameParser.load(decoding=DecodingOptions(verb_marginal=0.15)).parse(text)
    assert not off.frames and off.reason
    assert [(f.frame, dict(f.items)) for f in on.frames] == [("Locating", {"Sought_entity": "them"})]
    strict = FrameParser.load(decoding=DecodingOptions(verb_marginal=0.99)).parse(text)
    assert not strict.frames
    assert not FrameParser.load(decoding=DecodingOptions(verb_marginal=0.01)).parse("i lost my keys").frames


def test_map_relation_of_a_clause() -> None:
    """The place phrases after a verb, up to the next verb: far wins over near."""
    from dialogue.nlu.features import map_relation

    tokens = analyse("take the box on the table on the couch and go to the door")
    spatial = [""] * len(tokens)
    assert map_relation(tokens, spatial, 0) == "-"
    spatial[3:6] = ["near"] * 3
    assert map_relation(tokens, spatial, 0) == "near"
    spatial[6:9] = ["far"] * 3
    assert map_relation(tokens, spatial, 0) == "far"
    go = next(t.i for t in tokens if t.lemma == "go")
    assert map_relation(tokens, spatial, go) == "-"


def test_relation_prior_is_smoothed() -> None:
    parser = FrameParser.load()
    relations = parser.meta["map_relations"]
    assert relations["Bringing"]["far"] > 0 and relations["Taking"].get("far", 0) == 0
    assert 0 < parser._relation_p("Taking", "far") < parser._relation_p("Bringing", "far") < 1
    assert parser._relation_p("No_such_frame", "far") == 1 / 3


def test_a_particle_of_the_verb_ends_the_element_it_was_tagged_in() -> None:
    """The CRF tags "switch the light off in the kitchen" as one Device: the particle "off" of
    "switch" ends it and is the Operational_state the CRF gives it next."""
    parser = FrameParser.load()
    for text in ("please switch the light off in the kitchen", "turn the tv on in the living room"):
        (frame,) = parser.parse(text).frames
        assert frame.frame == "Change_operational_state"
        elements = dict(frame.items)
        assert elements["Device"] in {"the light", "the tv"}
        assert elements["Operational_state"] in {"off", "on"}
    # a particle before its object is no part of any element, as before
    assert parser.parse("please pick up the phone").cfr == 'TAKING(theme:"the phone")'


def test_no_huric_element_holds_a_particle_of_a_verb_outside_it(huric_en: Path) -> None:
    """What FrameParser._free_particles relies on: in HuRIC, a particle (spaCy's prt) of a verb
    outside an element is never inside it after its first word, so cutting there never cuts
    a span the corpus would mark."""
    from dialogue.huric import read_corpus
    from dialogue.nlu.data import from_huric

    checked = 0
    for cmd in map(from_huric, read_corpus(huric_en)):
        tokens = analyse(cmd.text)
        for frame in cmd.frames:
            for el in frame.elements:
                ids = [t.i for t in tokens if el.start is not None and el.start <= t.idx < el.end]
                for i in ids[1:]:
                    assert not (tokens[i].dep == "prt" and tokens[i].head not in ids), (cmd.text, el)
                checked += bool(ids)
    assert checked > 1000
