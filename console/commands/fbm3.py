"""`hri fbm3`: the RoCKIn@Home speech-understanding benchmark (FBM3) output.

One line per input: ``file|transcription|FRAME(element:"span",...)#...`` — audio files of a
directory through ASR and the frame parser, or sentences of a text file through the parser
alone (a line ``id|sentence`` keeps its id; a plain line is named ``FILE:LINE``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .asr import EngineOpt, NamesOpt, SentencesOpt, VoskOpt, make_engine, transcribe_files

AUDIO_SUFFIXES = (".wav", ".flac", ".ogg")


def _field(text: str) -> str:
    """A field of the pipe-separated line: one line, no pipes."""
    return " ".join(text.replace("|", " ").split())


def fbm3(
    wav_dir: Annotated[
        Path | None,
        typer.Option("--wav-dir", help="Directory of audio files (searched recursively, sorted)."),
    ] = None,
    text_file: Annotated[
        Path | None, typer.Option("--text-file", help="Text file: one command (or id|command) per line.")
    ] = None,
    engine: EngineOpt = "pocketsphinx",
    vosk_model: VoskOpt = None,
    names: NamesOpt = None,
    sentences: SentencesOpt = None,
) -> None:
    """Print `file|transcription|CFR` per input (FBM3). Failed files print `file||` and the reason on stderr."""
    if (wav_dir is None) == (text_file is None):
        typer.echo("error: give exactly one of --wav-dir DIR or --text-file FILE", err=True)
        raise typer.Exit(2)
    inputs: list[tuple[str, str | None]] = []  # (name, transcription or None when failed)
    if wav_dir is not None:
        if not wav_dir.is_dir():
            typer.echo(f"error: not a directory: {wav_dir}", err=True)
            raise typer.Exit(2)
        files = sorted(p for p in wav_dir.rglob("*") if p.is_file() and p.suffix.lower() in AUDIO_SUFFIXES)
        if not files:
            typer.echo(f"error: no audio files (*.wav) in {wav_dir}", err=True)
            raise typer.Exit(2)
        asr = make_engine(engine, vosk_model=vosk_model, names=names, sentences=sentences)
        for entry in transcribe_files(asr, files):
            name = str(Path(entry["file"]).relative_to(wav_dir))
            if "error" in entry:
                typer.echo(f"{name}: error: {entry['error']}", err=True)
                inputs.append((name, None))
            else:
                inputs.append((name, entry["text"]))
    else:
        assert text_file is not None
        try:
            lines = text_file.read_text(encoding="utf-8", errors="replace").splitlines()
        except OSError as err:
            typer.echo(f"error: cannot read {text_file}: {err}", err=True)
            raise typer.Exit(2) from None
        for k, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            ident, sep, sentence = line.partition("|")
            inputs.append((ident.strip(), sentence) if sep else (f"{text_file.name}:{k}", line))
    from dialogue.nlu import FrameParser

    parser = FrameParser.load()
    for name, text in inputs:
        if text is None:
            typer.echo(f"{_field(name)}||")
            continue
        cfr = parser.parse(text).cfr if text.strip() else ""
        typer.echo(f"{_field(name)}|{_field(text)}|{cfr}")
