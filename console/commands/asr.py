"""`hri asr`: transcribe WAV files, listen on the microphone, speak text (espeak-ng)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

if TYPE_CHECKING:
    from dialogue.asr import AsrEngine

app = typer.Typer(
    help="Speech: recognise WAV files or the microphone (pocketsphinx, whisper, vosk); speak text.",
    no_args_is_help=True,
    add_completion=False,
)

EngineOpt = Annotated[
    str, typer.Option("--engine", "-e", help="pocketsphinx (default, domain LM), whisper (tiny.en) or vosk.")
]
VoskOpt = Annotated[
    Path | None, typer.Option("--vosk-model", help="Vosk model directory (required for --engine vosk).")
]
NamesOpt = Annotated[
    list[str] | None,
    typer.Option("--name", help="An object or place name of the current map to expect (repeatable)."),
]

SentencesOpt = Annotated[
    list[Path] | None,
    typer.Option(
        "--lm-sentences",
        help="Sentences said in this home for pocketsphinx's domain LM (repeatable): a text file, one "
        'per line, or the JSONL of `hri nlu annotations export` (its "text").',
    ),
]


def read_sentences(paths: list[Path]) -> list[str]:
    """The sentences of text files (one per line) and JSONL files (each command's "text", read by
    ``dialogue.nlu.data.read_jsonl``); exits 2 with the reason for a file that cannot be read."""
    from dialogue.nlu.data import read_jsonl

    out: list[str] = []
    for path in paths:
        try:
            if path.suffix.lower() in (".jsonl", ".ndjson"):
                lines = [c.text for c in read_jsonl(path)]
            else:
                lines = path.read_text(encoding="utf-8").splitlines()
        except (OSError, ValueError) as err:  # UnicodeDecodeError is a ValueError
            typer.echo(f"error: {path}: {err}", err=True)
            raise typer.Exit(2) from None
        out += [line.strip() for line in lines if line.strip()]
    return out


def make_engine(
    engine: str,
    *,
    vosk_model: Path | None = None,
    names: list[str] | None = None,
    sentences: list[Path] | None = None,
) -> AsrEngine:
    """Create the engine or exit 2 with the reason (unknown name, missing package or model, LM
    sentences for an engine without a domain LM)."""
    from dialogue.asr import AsrError, create_engine

    if sentences and engine != "pocketsphinx":
        typer.echo(f"error: --lm-sentences needs --engine pocketsphinx ({engine} has no domain LM)", err=True)
        raise typer.Exit(2)
    extra = read_sentences(sentences) if sentences else []
    try:
        return create_engine(engine, extra_names=names or (), extra_sentences=extra, vosk_model=vosk_model)
    except (ValueError, AsrError) as err:
        typer.echo(f"error: {err}", err=True)
        raise typer.Exit(2) from None


def transcribe_files(asr: AsrEngine, files: list[Path]) -> list[dict[str, Any]]:
    """One entry per file, in order: {"file","text","engine","rtf"} or {"file","error"}."""
    from dialogue.asr import AsrError
    from dialogue.audio import AudioError, read_audio

    out: list[dict[str, Any]] = []
    for f in files:
        try:
            audio = read_audio(f, sample_rate_hz=asr.sample_rate_hz)
            result = asr.transcribe(audio.samples, audio.sample_rate_hz)
        except (AudioError, AsrError) as err:
            out.append({"file": str(f), "error": str(err)})
            continue
        out.append(
            {"file": str(f), "text": result.text, "engine": result.engine, "rtf": round(result.rtf, 4)}
        )
    return out


@app.command()
def transcribe(
    files: Annotated[list[Path], typer.Argument(help="WAV files (any rate and channel count).")],
    engine: EngineOpt = "pocketsphinx",
    vosk_model: VoskOpt = None,
    names: NamesOpt = None,
    sentences: SentencesOpt = None,
    json_output: Annotated[
        bool, typer.Option("--json", help='Print one JSON array: {"file","text","engine","rtf"} per file.')
    ] = False,
) -> None:
    """Transcribe WAV files. Unreadable files get an error entry (and exit status 1 without --json)."""
    asr = make_engine(engine, vosk_model=vosk_model, names=names, sentences=sentences)
    entries = transcribe_files(asr, files)
    if json_output:
        typer.echo(json.dumps(entries))
        return
    for e in entries:
        if "error" in e:
            typer.echo(f"{e['file']}: error: {e['error']}", err=True)
        else:
            typer.echo(f"{e['file']}\t{e['text']}")
    if any("error" in e for e in entries):
        raise typer.Exit(1)


@app.command()
def listen(
    engine: EngineOpt = "pocketsphinx",
    vosk_model: VoskOpt = None,
    names: NamesOpt = None,
    sentences: SentencesOpt = None,
    device: Annotated[
        str | None, typer.Option(help="Input device (index or name; default: the system's).")
    ] = None,
    seconds: Annotated[float, typer.Option(help="Stop after this long (s).")] = 30.0,
) -> None:
    """Listen on the microphone; print each utterance the VAD cuts (exit 2 if there is no microphone)."""
    import itertools

    from dialogue.asr.listener import transcribe_chunks
    from dialogue.audio import MicrophoneUnavailable, check_microphone, microphone_chunks

    dev: int | str | None = int(device) if device is not None and device.isdigit() else device
    try:
        name = check_microphone(dev)
    except MicrophoneUnavailable as err:
        typer.echo(f"error: {err}", err=True)
        raise typer.Exit(2) from None
    asr = make_engine(engine, vosk_model=vosk_model, names=names, sentences=sentences)
    typer.echo(f"listening on {name} for {seconds:.0f} s (Ctrl-C to stop)", err=True)
    n_chunks = int(seconds * 1000 / 30)
    try:
        for heard in transcribe_chunks(asr, itertools.islice(microphone_chunks(device=dev), n_chunks)):
            if heard.result.text:
                typer.echo(heard.result.text)
    except MicrophoneUnavailable as err:
        typer.echo(f"error: {err}", err=True)
        raise typer.Exit(2) from None
    except KeyboardInterrupt:
        pass


@app.command()
def say(
    text: Annotated[str, typer.Argument(help="What to say.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="WAV file to write.")],
    voice: Annotated[str, typer.Option(help="espeak-ng voice (en-us, en-gb, en-us+f3, ...).")] = "en-us",
    speed: Annotated[int, typer.Option(help="Words per minute (80..450).")] = 160,
    rate: Annotated[
        int | None, typer.Option(help="Sample rate of the file (Hz; default espeak-ng's).")
    ] = None,
) -> None:
    """Speak text with espeak-ng into a WAV file."""
    from dialogue.audio import write_wav
    from dialogue.tts import EspeakTts, TtsError

    try:
        audio = EspeakTts().synthesize(text, voice=voice, speed_wpm=speed, sample_rate_hz=rate)
        write_wav(out, audio)
    except (TtsError, ValueError, OSError) as err:
        typer.echo(f"error: {err}", err=True)
        raise typer.Exit(2) from None
    typer.echo(f"{out}: {audio.duration_s:.2f} s at {audio.sample_rate_hz} Hz")


@app.command()
def voices(language: Annotated[str, typer.Option(help="Language prefix.")] = "en") -> None:
    """List the espeak-ng voices of a language."""
    from dialogue.tts import EspeakTts, TtsError

    try:
        for v in EspeakTts().voices(language):
            typer.echo(f"{v.name}\t{v.gender}")
    except TtsError as err:
        typer.echo(f"error: {err}", err=True)
        raise typer.Exit(2) from None
