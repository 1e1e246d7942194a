"""PocketSphinx with the domain LM on synthesised commands, and a grammar on real Speech Commands."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dialogue.asr import AsrError, AsrResult
from dialogue.asr.metrics import score
from dialogue.asr.pocketsphinx_engine import PocketsphinxConfig, PocketsphinxEngine
from dialogue.audio import read_audio

from .conftest import Synth, golden_sentences


def _wer(engine: PocketsphinxEngine, synth: Synth, **kw: object) -> float:
    pairs = [(s, engine.transcribe(synth(s, **kw), 16_000).text) for s in golden_sentences()]
    return score(pairs).wer


def test_clean_synthesised_commands_wer_under_10_percent(ps_engine: PocketsphinxEngine, synth: Synth) -> None:
    assert _wer(ps_engine, synth) < 0.10


def test_noisy_and_other_voice(ps_engine: PocketsphinxEngine, synth: Synth) -> None:
    # measured: en-us at 20 dB SNR 0.26, en-gb at 170 wpm ~0.2 (British vowels vs a US model)
    assert _wer(ps_engine, synth, snr_db=20.0) < 0.35
    assert _wer(ps_engine, synth, voice="en-gb", speed_wpm=170) < 0.35


def test_result_fields_and_determinism(ps_engine: PocketsphinxEngine, synth: Synth) -> None:
    audio = synth("bring me the coffee mug")
    a = ps_engine.transcribe(audio, 16_000)
    b = ps_engine.transcribe(audio, 16_000)
    assert isinstance(a, AsrResult) and a.engine == "pocketsphinx"
    assert a.text == b.text == "bring me the coffee mug"
    assert a.confidence is not None and 0.0 <= a.confidence <= 1.0
    assert a.audio_s == pytest.approx(audio.size / 16_000)
    assert 0 < a.rtf < 2.0 and a.decode_s > 0
    silence = ps_engine.transcribe(np.zeros(16_000, np.int16), 16_000)
    assert silence.text == ""


def test_map_names_extend_the_vocabulary(synth: Synth) -> None:
    audio = synth("bring me the harmonica")
    plain = PocketsphinxEngine()
    assert "harmonica" not in plain.vocabulary
    assert "harmonica" not in plain.transcribe(audio, 16_000).text
    named = PocketsphinxEngine(PocketsphinxConfig(extra_names=("harmonica",)))
    assert named.transcribe(audio, 16_000).text == "bring me the harmonica"


def test_stream_matches_whole_utterance(ps_engine: PocketsphinxEngine, synth: Synth) -> None:
    """A stream's transcript is decoded over the whole utterance at `finish`: same as a file."""
    pairs = []
    for k, sentence in enumerate(golden_sentences()):
        audio = synth(sentence)
        with ps_engine.stream() as st:
            for i in range(0, audio.size, 480):  # 30 ms chunks, as arrays and as bytes
                st.accept(audio[i : i + 480].tobytes() if (i // 480 + k) % 2 else audio[i : i + 480])
            assert isinstance(st.partial(), str)
            result = st.finish()
        assert result.final_s <= result.decode_s
        assert result.text == ps_engine.transcribe(audio, 16_000).text
        pairs.append((sentence, result.text))
    assert score(pairs).wer < 0.10
    with pytest.raises(AsrError):
        st.accept(audio[:480])
    running = PocketsphinxEngine(PocketsphinxConfig(partial_results=True))
    with running.stream() as st:
        st.accept(audio)
        assert st.partial() != ""
    # an abandoned stream frees the decoder for the next one
    st2 = ps_engine.stream()
    st2.accept(audio[:1600])
    st2.close()
    assert ps_engine.transcribe(synth("go to the kitchen"), 16_000).text == "go to the kitchen"


def test_busy_engine_refuses_a_second_stream(synth: Synth) -> None:
    engine = PocketsphinxEngine(PocketsphinxConfig(lock_timeout_s=0.0))
    first = engine.stream()
    with pytest.raises(AsrError, match="another utterance"):
        engine.stream()
    first.close()
    engine.stream().close()


def test_config_validation() -> None:
    with pytest.raises(ValueError):
        PocketsphinxConfig(mode="grammar")
    with pytest.raises(ValueError):
        PocketsphinxConfig(mode="nonsense")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        PocketsphinxConfig(dither_std=-1)
    for mass in (0.0, 1.0):
        with pytest.raises(ValueError, match="discount_mass"):
            PocketsphinxConfig(discount_mass=mass)
    with pytest.raises(AsrError, match="no pronunciation"):
        PocketsphinxEngine.for_phrases(["go", "blorptastic"])


def test_speech_commands_single_words_with_a_grammar(speech_commands: Path) -> None:
    """Real one-second recordings (Speech Commands v0.01, 30 words): a 30-word JSGF grammar, the
    robot's ten command words, five speakers each. Measured on all 300 files: 81 % correct."""
    words = sorted(p.name for p in speech_commands.iterdir() if p.is_dir())
    assert len(words) == 30
    engine = PocketsphinxEngine.for_phrases(words)
    targets = ["go", "stop", "left", "right", "yes", "no", "up", "down", "on", "off"]
    correct = total = 0
    for word in targets:
        for wav in sorted((speech_commands / word).glob("*.wav"))[:5]:
            audio = read_audio(wav)
            correct += engine.transcribe(audio.samples, audio.sample_rate_hz).text == word
            total += 1
    assert total == 50
    assert correct / total >= 0.6  # chance is 1/30
