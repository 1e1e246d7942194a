"""`hri asr transcribe` (JSON shape, order, bad files) and `hri fbm3` (text and WAV directory)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from console.cli import app
from dialogue.audio import Audio, resample, write_wav

from .conftest import Synth

runner = CliRunner()


def _wavs(tmp_path: Path, synth: Synth) -> list[Path]:
    a = tmp_path / "a_kitchen.wav"
    write_wav(a, Audio(synth("go to the kitchen"), 16_000))
    b = tmp_path / "b_mug.wav"  # stereo 48 kHz
    import soundfile

    up = resample(synth("bring me the coffee mug"), 16_000, 48_000)
    soundfile.write(str(b), np.stack([up, up], axis=1), 48_000, subtype="PCM_16")
    bad = tmp_path / "c_bad.wav"
    bad.write_bytes(b"RIFF....WAVEjunk")
    return [a, b, bad]


def test_transcribe_json(tmp_path: Path, synth: Synth) -> None:
    files = _wavs(tmp_path, synth)
    r = runner.invoke(app, ["asr", "transcribe", *map(str, files), str(tmp_path / "missing.wav"), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert isinstance(out, list) and [e["file"] for e in out] == [
        *map(str, files),
        str(tmp_path / "missing.wav"),
    ]
    assert set(out[0]) == {"file", "text", "engine", "rtf"} and set(out[1]) == set(out[0])
    assert out[0]["text"] == "go to the kitchen" and out[1]["text"] == "bring me the coffee mug"
    assert out[0]["engine"] == "pocketsphinx" and out[0]["rtf"] > 0
    assert set(out[2]) == {"file", "error"} and "c_bad.wav" in out[2]["error"]
    assert "no such file" in out[3]["error"]
    plain = runner.invoke(app, ["asr", "transcribe", *map(str, files)])
    assert plain.exit_code == 1 and "go to the kitchen" in plain.stdout and "c_bad.wav" in plain.stderr


def test_engine_errors_and_no_microphone() -> None:
    r = runner.invoke(app, ["asr", "transcribe", "x.wav", "--engine", "nope"])
    assert r.exit_code == 2 and "unknown ASR engine" in r.stderr
    r = runner.invoke(app, ["asr", "transcribe", "x.wav", "--engine", "vosk"])
    assert r.exit_code == 2 and "--vosk-model" in r.stderr
    from .test_audio_input import _has_input_device

    if not _has_input_device():
        r = runner.invoke(app, ["asr", "listen"])
        assert r.exit_code == 2 and "no microphone found" in r.stderr


def test_fbm3_text_file(tmp_path: Path) -> None:
    f = tmp_path / "commands.txt"
    f.write_text("go to the kitchen and bring me a glass of water\n\ncmd7|follow the doctor\n%%%%\n")
    r = runner.invoke(app, ["fbm3", "--text-file", str(f)])
    assert r.exit_code == 0, r.output
    assert r.stdout.splitlines() == [
        'commands.txt:1|go to the kitchen and bring me a glass of water|MOTION(goal:"to the kitchen")'
        '#BRINGING(beneficiary:"me",theme:"a glass of water")',
        'cmd7|follow the doctor|COTHEME(cotheme:"the doctor")',
        "commands.txt:4|%%%%|",
    ]
    assert runner.invoke(app, ["fbm3"]).exit_code == 2


def test_fbm3_wav_dir(tmp_path: Path, synth: Synth) -> None:
    _wavs(tmp_path, synth)
    r = runner.invoke(app, ["fbm3", "--wav-dir", str(tmp_path)])
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert lines[0] == 'a_kitchen.wav|go to the kitchen|MOTION(goal:"to the kitchen")'
    assert lines[1].startswith("b_mug.wav|bring me the coffee mug|BRINGING(")
    assert lines[2] == "c_bad.wav||" and "c_bad.wav" in r.stderr
    assert all(line.count("|") >= 2 for line in lines)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert runner.invoke(app, ["fbm3", "--wav-dir", str(empty)]).exit_code == 2


def test_lm_sentences_teach_transcribe_what_this_home_says(tmp_path: Path, synth: Synth) -> None:
    """--lm-sentences: a text file or the labels' JSONL export; other engines are refused."""
    said = "welcome the visitor at the door"
    wav = tmp_path / "dinner.wav"
    write_wav(wav, Audio(synth(said), 16_000))
    plain = json.loads(runner.invoke(app, ["asr", "transcribe", str(wav), "--json"]).stdout)
    assert plain[0]["text"] != said
    text_file = tmp_path / "said.txt"
    text_file.write_text(f"\n{said}\n")
    labels = tmp_path / "labels.jsonl"
    labels.write_text(json.dumps({"text": said, "frames": []}) + "\n")
    for source in (text_file, labels):
        r = runner.invoke(app, ["asr", "transcribe", str(wav), "--lm-sentences", str(source), "--json"])
        assert r.exit_code == 0, r.output
        assert json.loads(r.stdout)[0]["text"] == said
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"text": "go"}\n[1, 2]\n')
    r = runner.invoke(app, ["asr", "transcribe", str(wav), "--lm-sentences", str(bad)])
    assert r.exit_code == 2 and "bad.jsonl:2" in r.stderr
    r = runner.invoke(app, ["asr", "transcribe", str(wav), "--lm-sentences", str(tmp_path / "none.txt")])
    assert r.exit_code == 2 and "none.txt" in r.stderr
    r = runner.invoke(
        app, ["asr", "transcribe", str(wav), "--engine", "whisper", "--lm-sentences", str(text_file)]
    )
    assert r.exit_code == 2 and "needs --engine pocketsphinx" in r.stderr
