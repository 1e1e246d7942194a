"""The HuRIC `.hrc` reader, on real corpus files."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest

from dialogue.huric import HuricFormatError, parse_hrc, read_corpus, read_hrc


def test_reads_one_real_file(huric_en: Path) -> None:
    ex = read_hrc(huric_en / "Release1" / "3554.hrc")
    cmd = ex.command
    assert ex.id == "3554" and ex.subcorpus == "Release1"
    assert cmd.sentence == "take the cover on the bed in the bedroom"
    assert [t.surface for t in cmd.tokens][:3] == ["take", "the", "cover"]
    assert cmd.token(3).lemma == "cover" and cmd.token(3).pos == "NN"
    assert len(cmd.dependencies) == 9
    root = next(d for d in cmd.dependencies if d.type == "root")
    assert (root.head, root.dependent) == (0, 1)
    (frame,) = cmd.frames
    assert frame.name == "Bringing" and frame.lexical_unit == (1,)
    theme, goal = frame.elements
    assert theme.type == "Theme" and theme.token_ids == (2, 3) and theme.semantic_head == 3
    assert cmd.text_of(goal.token_ids) == "on the bed in the bedroom"
    assert cmd.char_span(theme.token_ids) == (5, 14)
    cover = next(e for e in ex.entities if e.type == "Cover")
    assert cover.lexical_references == ("cover",)
    assert cover.coordinate is not None and (cover.coordinate.x, cover.coordinate.y) == (6.0, 14.0)
    assert cover.attribute("support_ability") == ("false",)
    bedroom = next(e for e in ex.entities if e.type == "Bedroom")
    assert bedroom.lexical_references == ("bedroom", "bed room")
    assert {(g.atom, g.token_id) for g in ex.groundings} >= {(cover.atom, 3)}


def test_reads_whole_corpus(huric_en: Path) -> None:
    corpus = read_corpus(huric_en)
    assert len(corpus) == 527
    assert Counter(e.subcorpus for e in corpus) == {
        "Robocup": 167, "Rockin2": 120, "Rockin1": 116, "Release1": 83, "Simpleset": 41,
    }  # fmt: skip
    frames = Counter(f.name for e in corpus for f in e.command.frames)
    assert sum(frames.values()) == 616
    assert frames["Bringing"] == 128 and frames["Motion"] == 112
    multi = [e for e in corpus if len(e.command.frames) > 1]
    assert len(multi) == 83
    for e in corpus:  # every sentence is its tokens joined by spaces
        assert e.command.sentence == " ".join(t.surface for t in e.command.tokens)


def test_malformed_xml_names_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "broken.hrc"
    bad.write_text("<huricExample id='1'><commands><command>", encoding="utf-8")
    with pytest.raises(HuricFormatError, match=r"broken\.hrc"):
        read_hrc(bad)


def test_missing_structure_is_reported() -> None:
    with pytest.raises(HuricFormatError, match=r"x\.hrc: root element"):
        parse_hrc("<other/>", name="x.hrc")
    with pytest.raises(HuricFormatError, match="no <command>"):
        parse_hrc("<huricExample id='2'><commands/></huricExample>", name="y.hrc")
    text = (
        "<huricExample id='3'><commands><command><sentence>go</sentence><tokens>"
        "<token id='1' lemma='go' pos='VB' surface='go'/></tokens><semantics><frames>"
        "<frame name='Motion'><lexicalUnit><token id='7'/></lexicalUnit></frame>"
        "</frames></semantics></command></commands></huricExample>"
    )
    with pytest.raises(HuricFormatError, match="outside"):
        parse_hrc(text, name="z.hrc")


def test_missing_file_is_reported(tmp_path: Path) -> None:
    with pytest.raises(HuricFormatError, match="cannot read"):
        read_hrc(tmp_path / "none.hrc")
    with pytest.raises(FileNotFoundError):
        read_corpus(tmp_path / "nowhere")


def test_format_hrc_writes_back_every_corpus_file_exactly(huric_en: Path) -> None:
    from dialogue.huric import format_hrc

    examples = read_corpus(huric_en)
    assert len(examples) == 527
    for ex in examples:
        text = format_hrc(ex)
        assert text.startswith('<?xml version="1.0" encoding="UTF-8"?>\n<huricExample')
        assert parse_hrc(text, path=ex.path) == ex, ex.path


def test_annotate_rebuilds_huric_from_a_cfr_line(huric_en: Path) -> None:
    """What the console stores from an operator's CFR line, against HuRIC's own annotation of
    the same 527 sentences: the spans are found in the sentence, and the lexical unit and the
    semantic head (which a CFR line does not give) are mostly HuRIC's."""
    from dialogue.nlu.data import annotate, from_huric, to_huric

    elements = same_span = same_head = frames = same_lu = 0
    for ex in read_corpus(huric_en):
        gold = from_huric(ex)
        rebuilt = from_huric(to_huric(annotate(gold.text, gold.command_frames()), ex.id))
        assert rebuilt.command_frames() == gold.command_frames()
        for g, r in zip(gold.frames, rebuilt.frames, strict=True):
            frames += 1
            same_lu += [gold.text[s:e] for s, e in g.lexical_unit] == [
                rebuilt.text[s:e] for s, e in r.lexical_unit
            ]
            # a CFR line holds one span per element type: HuRIC's two Themes of a frame are one
            for ge, re_ in zip(g.elements, r.elements, strict=False):
                elements += 1
                same_span += (ge.start, ge.end) == (re_.start, re_.end)
                same_head += (ge.start, ge.end, ge.head) == (re_.start, re_.end, re_.head)
    # measured: 1099 elements, spans 0.992, span + head 0.930; 616 frames, lexical unit 0.909
    assert same_span / elements > 0.985
    assert same_head / elements > 0.92
    assert same_lu / frames > 0.90
