"""PocketSphinx (CMU Sphinx 5.x) — the embedded default recogniser.

The acoustic model and CMUdict ship in the ``pocketsphinx`` wheel. Three ways to decode:

- ``"domain"`` (default): a trigram LM of the robot's commands (HuRIC sentences + the semantic
  map's names, see :mod:`dialogue.asr.domain`) with a dictionary of only those words — accurate
  and fast, since the search space is a few hundred words;
- ``"grammar"``: a JSGF grammar accepting exactly one of `phrases` (single words, fixed commands);
- ``"generic"``: the wheel's general US-English LM and full CMUdict (the baseline).

Cepstral mean normalisation needs the utterance's own mean: decoding with the mean of earlier
audio (a live running decode) loses many words on synthesised and new-speaker speech (measured:
"bring me little bit want" for "bring me the coffee mug"). So the final transcript of both a
file (`transcribe`) and a stream is decoded over the whole utterance (``full_utt``) from a fresh
front end, deterministically; with `partial_results` a stream also decodes as chunks arrive.
That final decode costs RTF x the utterance's length, so a stream can start it early, in a
background thread, on the audio up to a pause (`prepare(end_sample)`, which the listener calls
60 ms into a silence); `finish(end_sample)` then returns that result at once. One utterance at
a time per engine (a decoder holds one).
"""

from __future__ import annotations

import os
import tempfile
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from .base import AsrEngine, AsrError, AsrResult, AsrStream, AsrUnavailable

__all__ = ["PocketsphinxConfig", "PocketsphinxEngine"]


@dataclass(frozen=True, kw_only=True)
class PocketsphinxConfig:
    """How to decode.

    `extra_names`: object/place names of the current map added to the domain LM.
    `phrases`: what the ``"grammar"`` mode accepts. `exclude`: sentences held out of the domain
    LM (for honest benchmarks). `extra_sentences`: sentences said in this home (the console's
    command labels) added to the domain LM, after `exclude`. `corpus_names`: add HuRIC's map
    names to the LM.
    `operator_phrases`: add what operators say that HuRIC lacks ("look left", "what time is
    it", "tell me where the {name} is"; ``domain.OPERATOR_PHRASES``) to the LM.
    `hmm_dir`: another acoustic model directory (default: the wheel's en-us).
    `lock_timeout_s`: how long a new stream waits for one still open.
    `dither_std`: standard deviation (int16 units) of seeded Gaussian noise added before decoding.
    The acoustic model never saw digital silence (synthesised or gated audio): its features
    become extreme there and words are lost; a noise floor at about -50 dBFS fixes that and
    does not harm real recordings (tests on Speech Commands). 0 turns it off.
    `language_weight`: the LM weight (PocketSphinx ``-lw``) and `discount_mass`: the share of
    each n-gram context's probability the domain LM keeps back for unseen words after it (Katz
    back-off). 7.0 and 0.3 were chosen on 60 HuRIC commands held out of the LM (seed 1 of
    ``benchmarks/speech_huric.py``'s sampling, disjoint from its seed-0 sample), 5 voices: mean WER
    0.215 against 0.242 for the earlier 10.0 and 0.5 (docs/speech.md).
    `pad_s`: that noise floor alone, decoded before and after each utterance, so audio cut
    tightly around the words (files, push-to-talk) still starts and ends in "silence".
    `partial_results`: also decode a stream as chunks arrive, for `partial()` (costs CPU twice).
    `fwdflat`: PocketSphinx's second (flat-lexicon) search pass; None (default): off for the
    domain LM and grammars, where it halves the decode time at no cost in WER (the 17 golden
    commands in 4 espeak voices: mean WER 0.167 with it, 0.150 without), on for the generic LM.
    """

    mode: Literal["domain", "grammar", "generic"] = "domain"
    extra_names: tuple[str, ...] = ()
    phrases: tuple[str, ...] = ()
    exclude: tuple[str, ...] = ()
    extra_sentences: tuple[str, ...] = ()
    corpus_names: bool = False
    operator_phrases: bool = True
    hmm_dir: Path | None = None
    lock_timeout_s: float = 5.0
    dither_std: float = 100.0
    language_weight: float = 7.0
    discount_mass: float = 0.3
    pad_s: float = 0.25
    seed: int = 0
    partial_results: bool = False
    fwdflat: bool | None = None

    def __post_init__(self) -> None:
        if self.mode not in ("domain", "grammar", "generic"):
            raise ValueError(f"mode must be domain, grammar or generic, got {self.mode!r}")
        if self.mode == "grammar" and not any(p.strip() for p in self.phrases):
            raise ValueError("grammar mode needs at least one phrase")
        if self.lock_timeout_s < 0:
            raise ValueError("lock_timeout_s must be >= 0")
        if not 0 <= self.dither_std <= 2000:
            raise ValueError(f"dither_std must be in [0, 2000], got {self.dither_std}")
        if self.language_weight <= 0:
            raise ValueError("language_weight must be > 0")
        if not 0 < self.discount_mass < 1:
            raise ValueError(f"discount_mass must be in (0, 1), got {self.discount_mass}")
        if not 0 <= self.pad_s <= 2:
            raise ValueError(f"pad_s must be in [0, 2], got {self.pad_s}")


class _PsStream(AsrStream):
    def __init__(self, engine: PocketsphinxEngine, *, full_utterance: bool = False) -> None:
        super().__init__(engine=engine.name, sample_rate_hz=engine.sample_rate_hz)
        self._owner = engine
        self._dec = engine._decoder
        self._dec.start_utt()
        self._ended = False
        self._dither = engine.config.dither_std
        self._rng = np.random.default_rng(engine.config.seed)
        self._pad = np.zeros(int(engine.config.pad_s * self.sample_rate_hz), np.int16)
        self._full = full_utterance
        self._held: list[np.ndarray] = []
        self._running = not full_utterance and engine.config.partial_results
        if self._pad.size and self._running:
            self._feed(self._pad)
        # speculative final decode (prepare): one worker thread, the latest request wins
        self._cv = threading.Condition()
        self._worker: threading.Thread | None = None
        self._want: int | None = None  # requested end sample, not started yet
        self._busy: int | None = None  # end sample being decoded now
        self._spec: tuple[int, tuple[str, float | None]] | None = None  # a finished decode
        self._stop = False

    def _feed(self, chunk: np.ndarray, *, full_utt: bool = False) -> None:
        if self._dither > 0:
            noisy = chunk + self._rng.normal(0.0, self._dither, chunk.size)
            chunk = np.clip(np.round(noisy), -32768, 32767).astype(np.int16)
        self._dec.process_raw(chunk.tobytes(), False, full_utt)

    def _accept(self, chunk: np.ndarray) -> None:
        with self._cv:
            self._held.append(chunk)
        if self._running:
            self._feed(chunk)

    def partial(self) -> str:
        hyp = self._dec.hyp()
        return str(hyp.hypstr) if hyp is not None else ""

    def _audio(self, end_sample: int | None) -> np.ndarray:
        with self._cv:
            chunks = list(self._held)
        audio = np.concatenate(chunks) if chunks else np.zeros(0, np.int16)
        return audio if end_sample is None else audio[:end_sample]

    def _decode(self, audio: np.ndarray) -> tuple[str, float | None]:
        """The final decode: a fresh front end, normalised over the whole utterance, seeded noise
        (so `transcribe`, `finish` and a prepared decode of the same audio agree exactly)."""
        if not self._ended:
            self._ended = True
            self._dec.end_utt()
        self._dec.reinit_feat()
        self._dec.set_cmn(self._owner._initial_cmn)
        self._dec.start_utt()
        self._ended = False
        self._rng = np.random.default_rng(self._owner.config.seed)
        self._feed(np.concatenate([self._pad, audio, self._pad]), full_utt=True)
        return self._end_utterance()

    def _end_utterance(self) -> tuple[str, float | None]:
        """End the decoder's utterance: its transcript and a confidence in [0, 1]."""
        self._ended = True
        self._dec.end_utt()
        hyp = self._dec.hyp()
        if hyp is None:
            return "", None
        confidence = float(self._dec.get_logmath().exp(hyp.prob))
        return str(hyp.hypstr), min(1.0, max(0.0, confidence))

    def _prepare(self, end_sample: int) -> None:
        if self._full or self._running:  # a running decode owns the decoder while chunks arrive
            return
        with self._cv:
            if end_sample in (self._busy, self._want) or (self._spec and self._spec[0] == end_sample):
                return
            self._want = end_sample
            if self._worker is None:
                self._worker = threading.Thread(target=self._work, name="pocketsphinx-prepare", daemon=True)
                self._worker.start()
            self._cv.notify_all()

    def prepared(self, end_sample: int) -> str | None:
        with self._cv:
            spec = self._spec
        return spec[1][0] if spec is not None and spec[0] == end_sample else None

    def _work(self) -> None:
        while True:
            with self._cv:
                while self._want is None and not self._stop:
                    self._cv.wait()
                if self._stop or self._want is None:
                    return
                end: int = self._want
                self._want, self._busy = None, end
            try:
                result = self._decode(self._audio(end))
            except Exception:  # finish() decodes again and reports the error
                result = None
            with self._cv:
                self._busy = None
                self._spec = (end, result) if result is not None else None
                self._cv.notify_all()

    def _stop_worker(self) -> None:
        """Cancel a request not started, wait for a decode in progress, end the thread."""
        with self._cv:
            self._want = None
            self._stop = True
            self._cv.notify_all()
            while self._busy is not None:
                self._cv.wait()
        if self._worker is not None:
            self._worker.join()
            self._worker = None

    def _finish(self) -> tuple[str, float | None]:
        if self._full:
            self._feed(np.concatenate([self._pad, *self._held, self._pad]), full_utt=True)
            return self._end_utterance()
        self._stop_worker()
        end = self._end_sample
        if self._spec is not None and self._spec[0] == (self._n_samples if end is None else end):
            return self._spec[1]  # decoded while the speaker was silent
        # A running decode (partial_results) used the cepstral mean of earlier audio, which costs
        # many words on a new speaker or level; the final answer is decoded normalised over the
        # utterance.
        return self._decode(self._audio(end))

    def _release(self) -> None:
        try:
            self._stop_worker()
            if not self._ended:  # abandoned: close the utterance so the decoder can start another
                self._ended = True
                self._dec.end_utt()
        except RuntimeError:
            pass
        finally:
            self._owner._lock.release()


class PocketsphinxEngine(AsrEngine):
    """PocketSphinx with a domain LM (default), a JSGF grammar or the generic LM."""

    name: ClassVar[str] = "pocketsphinx"

    def __init__(self, config: PocketsphinxConfig | None = None) -> None:
        self.config = config or PocketsphinxConfig()
        try:
            import pocketsphinx
        except ImportError as err:
            raise AsrUnavailable(
                f"the pocketsphinx engine needs 'pip install pocketsphinx' ({err})"
            ) from None
        self._ps: Any = pocketsphinx
        self.vocabulary: tuple[str, ...] = ()
        self.unpronounceable: tuple[str, ...] = ()
        self._decoder = self._make_decoder()
        self._initial_cmn = str(self._decoder.get_cmn(False))
        self._lock = threading.Lock()
        # the first decode pages in the acoustic model: do it now rather than on the first command
        self.transcribe(np.zeros(self.sample_rate_hz // 2, np.int16), self.sample_rate_hz)

    def _make_decoder(self) -> Any:
        ps, cfg = self._ps, self.config
        model = Path(ps.get_model_path()) / "en-us"
        kwargs: dict[str, Any] = {
            "hmm": str(cfg.hmm_dir or model / "en-us"),
            "samprate": self.sample_rate_hz,
            "logfn": os.devnull,
            "remove_noise": False,
            "fwdflat": cfg.fwdflat if cfg.fwdflat is not None else cfg.mode == "generic",
        }
        if cfg.mode == "generic":
            kwargs.update(lm=str(model / "en-us.lm.bin"), dict=str(model / "cmudict-en-us.dict"))
            return self._decoder_with(kwargs, {})
        from .domain import build_domain_model, build_jsgf, normalize_text

        if cfg.mode == "domain":
            dm = build_domain_model(
                cfg.extra_names,
                exclude=cfg.exclude,
                extra_sentences=cfg.extra_sentences,
                discount_mass=cfg.discount_mass,
                corpus_names=cfg.corpus_names,
                operator_phrases=cfg.operator_phrases,
            )
            self.vocabulary, self.unpronounceable = dm.words, dm.unpronounceable
            kwargs["lw"] = cfg.language_weight
            return self._decoder_with(kwargs, {"lm": dm.arpa, "dict": dm.dictionary})
        from .domain import _pronounce, load_dictionary

        words = sorted({w for p in cfg.phrases for w in normalize_text(p).split()})
        dictionary = load_dictionary(None)
        lines: list[str] = []
        missing: list[str] = []
        for w in words:
            prons = _pronounce(w, dictionary)
            if not prons:
                missing.append(w)
            lines.extend(f"{w} {p}" if k == 0 else f"{w}({k + 1}) {p}" for k, p in enumerate(prons))
        if missing:
            raise AsrError(f"no pronunciation for grammar word(s): {', '.join(missing)}")
        self.vocabulary = tuple(words)
        return self._decoder_with(kwargs, {"jsgf": build_jsgf(cfg.phrases), "dict": "\n".join(lines) + "\n"})

    def _decoder_with(self, kwargs: dict[str, Any], files: dict[str, str]) -> Any:
        """A Decoder whose `files` (lm / dict / jsgf text) are written to temporary files first."""
        with tempfile.TemporaryDirectory(prefix="hri-ps-") as tmp:
            for key, text in files.items():
                path = Path(tmp) / f"domain.{key}"
                path.write_text(text, encoding="utf-8")
                kwargs[key] = str(path)
            try:
                return self._ps.Decoder(**kwargs)
            except (RuntimeError, ValueError) as err:
                raise AsrError(f"PocketSphinx could not be initialised ({err})") from None

    def stream(self) -> AsrStream:
        """A stream for one utterance; waits up to `lock_timeout_s` for a stream still open."""
        return self._open(full_utterance=False)

    def _open(self, *, full_utterance: bool) -> _PsStream:
        if not self._lock.acquire(timeout=self.config.lock_timeout_s):
            raise AsrError("the pocketsphinx engine is decoding another utterance; open another engine")
        try:
            self._decoder.reinit_feat()  # a fresh front end: no state from earlier audio
            self._decoder.set_cmn(self._initial_cmn)
            return _PsStream(self, full_utterance=full_utterance)
        except BaseException:
            self._lock.release()
            raise

    def transcribe(self, samples: np.ndarray, sample_rate_hz: int) -> AsrResult:
        """Recognise one whole utterance, normalised over itself (independent of earlier calls)."""
        return self._transcribe_with(self._open(full_utterance=True), samples, sample_rate_hz)

    @classmethod
    def for_phrases(cls, phrases: Sequence[str]) -> PocketsphinxEngine:
        """An engine that recognises exactly one of `phrases` (a JSGF grammar)."""
        return cls(PocketsphinxConfig(mode="grammar", phrases=tuple(phrases)))
