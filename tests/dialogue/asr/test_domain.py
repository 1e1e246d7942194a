"""The spoken domain: normalisation, the shipped LM corpus, the domain LM and grammars, WER."""

from __future__ import annotations

from pathlib import Path

import pytest

from dialogue.asr.domain import (
    CORPUS_FILE,
    NAMES_FILE,
    build_domain_model,
    build_jsgf,
    corpus_sentences,
    normalize_text,
    number_to_words,
    write_corpus_files,
)
from dialogue.asr.metrics import score, word_edits


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("Go to the kitchen.", "go to the kitchen"),
        ("turn right by 90 degrees", "turn right by ninety degrees"),
        ("rotate 180", "rotate one hundred eighty"),
        ("do n't go , I 'd like it", "don't go i'd like it"),
        ("the washing-machine / shower_room", "the washing machine shower room"),
        ("Robot, please: turn off the TV!", "robot please turn off the tv"),
        ("   ", ""),
    ],
)
def test_normalize_text(text: str, expected: str) -> None:
    assert normalize_text(text) == expected


def test_number_to_words() -> None:
    assert [number_to_words(n) for n in (0, 13, 40, 99, 101, 2024)] == [
        "zero",
        "thirteen",
        "forty",
        "ninety nine",
        "one hundred one",
        "two thousand twenty four",
    ]
    with pytest.raises(ValueError):
        number_to_words(-1)


def test_shipped_corpus_is_rebuilt_from_huric(huric_en: Path, tmp_path: Path) -> None:
    n, m = write_corpus_files([huric_en], out_dir=tmp_path)
    assert n == len(corpus_sentences()) and n > 500 and m > 300
    assert (tmp_path / CORPUS_FILE.name).read_text() == CORPUS_FILE.read_text()
    assert (tmp_path / NAMES_FILE.name).read_text() == NAMES_FILE.read_text()


def test_domain_model_words_names_and_exclusion() -> None:
    base = build_domain_model()
    assert "bring" in base.words and "kitchen" in base.words
    assert base.arpa.startswith("\n\\data\\") or "\\data\\" in base.arpa
    assert "harmonica" not in base.words
    with_names = build_domain_model(["Harmonica", "blorptastic gizmo"])
    assert "harmonica" in with_names.words and "gizmo" in with_names.words
    assert "blorptastic" in with_names.unpronounceable  # reported, not guessed
    assert "bring me the harmonica" in with_names.sentences
    held = "go to the kitchen"
    assert held in base.sentences
    assert held not in build_domain_model(exclude=[held]).sentences
    # every LM word has a dictionary entry, compounds are split ("bedstand" = bed + stand)
    entries = {line.split()[0].split("(")[0] for line in base.dictionary.splitlines()}
    assert set(base.words) == entries
    assert "bedstand" in base.words


def test_numbers_are_in_the_domain_and_exclusion_covers_templates() -> None:
    said = "turn right by thirty degrees"
    base = build_domain_model()
    assert said in base.sentences and {"thirty", "ninety", "degrees", "meters"} <= set(base.words)
    held = build_domain_model(exclude=["turn right by 30 degrees"])  # normalised like the LM
    assert said not in held.sentences and "turn left by thirty degrees" in held.sentences


def test_jsgf_grammar() -> None:
    g = build_jsgf(["Go", "stop", "turn left", "stop"])
    assert g.startswith("#JSGF V1.0;") and "public <commands> = go | stop | turn left;" in g
    with pytest.raises(ValueError):
        build_jsgf(["", "  "])


def test_word_error_rate() -> None:
    assert word_edits("go to the kitchen", "Go to the kitchen.") == (0, 4)
    assert word_edits("go to the kitchen", "go the kitten") == (2, 4)
    assert word_edits("stop", "") == (1, 1)
    counts = score([("go to the kitchen", "go to kitchen"), ("follow me", "follow me")])
    assert (counts.edits, counts.words, counts.wrong_sentences) == (1, 6, 1)
    assert counts.wer == pytest.approx(1 / 6) and counts.ser == 0.5


def test_operator_phrases_huric_lacks_are_in_the_lm_unless_turned_off() -> None:
    lm = build_domain_model(["banana"])
    assert {"look left", "what time is it", "who are you"} <= set(lm.sentences)
    assert "tell me where the banana is" in lm.sentences  # an operator template with a map name
    assert {"yes", "never mind", "the banana", "the red one", "what are you holding"} <= set(lm.sentences)
    assert {"tell", "time", "many"} <= set(lm.words)
    plain = build_domain_model(["banana"], operator_phrases=False)
    assert "look left" not in plain.sentences and "tell me where the banana is" not in plain.sentences
    assert "bring me the banana" in plain.sentences  # HuRIC's kinds of command stay
    assert "tell" not in plain.words  # no HuRIC sentence says it


def test_sentences_said_in_this_home_join_the_lm_even_when_held_out() -> None:
    said = "Tell Granny Annie that dinner is ready!"
    base = build_domain_model()
    assert "granny" not in base.words and "annie" not in base.words
    lm = build_domain_model(extra_sentences=[said, "", "  "], exclude=[said, "go to the kitchen"])
    assert "tell granny annie that dinner is ready" in lm.sentences  # normalised like the rest
    assert {"granny", "annie", "dinner"} <= set(lm.words)
    assert "go to the kitchen" not in lm.sentences  # exclude still holds the corpus out
    odd = build_domain_model(extra_sentences=["bring the zorblax to granny"])
    assert "zorblax" in odd.unpronounceable and "bring the to granny" in odd.sentences
