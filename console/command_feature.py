"""Commands in words: `POST /api/command`, the command box, and the dialogue log.

Text (typed, or transcribed by ASR) goes through the frame parser, grounding on the console's
world model, the dialogue manager, and the task executor. The robot's reply is spoken on the
robot (``Say``) and shown in the log.
"""

from __future__ import annotations

import base64
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field

from dialogue.frames import CommandFrame, format_cfr
from dialogue.grounding import Grounding, ground_element, ground_frame, ground_result
from dialogue.manager import (
    DialogueManager,
    asks_to_repeat,
    asks_what_doing,
    asks_what_is_held,
    confirmation,
    inventory_question,
    is_stop,
)
from robot_io.messages import Say

from .annotations import DB_NAME as ANNOTATIONS_DB
from .annotations import AnnotationError, AnnotationStore, CommandLabel
from .executor import TaskExecutor
from .features import Feature
from .world_model import ConsoleWorldModel, Knowledge

if TYPE_CHECKING:
    import viser
    from fastapi import APIRouter

    from dialogue.asr.base import AsrEngine
    from dialogue.nlu.parser import FrameParser, ParseResult

    from .runtime import ConsoleRuntime

log = logging.getLogger(__name__)

MAX_TEXT_CHARS = 2000
MAX_UTTERANCE_S = 30


class CommandRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    text: str = Field(max_length=MAX_TEXT_CHARS, description="an English command, e.g. 'bring me the mug'")


def _cfr_frames(cfr: str) -> list[CommandFrame]:
    """The frames of an operator's CFR line; AnnotationError saying where it is malformed."""
    from dialogue.frames import CfrSyntaxError, parse_cfr

    try:
        return parse_cfr(cfr)
    except CfrSyntaxError as exc:
        raise AnnotationError(str(exc)) from None


class RetrainError(RuntimeError):
    """Retraining cannot start: no corpus was given, or a training is running."""


class CommandBody(CommandRequest):
    cfr: str | None = Field(
        default=None,
        max_length=4 * MAX_TEXT_CHARS,
        description="what the text means, as a CFR line, acted on instead of the parse (a corrected label)",
    )


class AnnotationRequest(BaseModel):
    """The frames a command should be understood as: a CFR line, or the frames as JSON."""

    model_config = ConfigDict(extra="forbid")
    text: str = Field(min_length=1, max_length=MAX_TEXT_CHARS, description="the command as said or typed")
    cfr: str | None = Field(
        default=None,
        max_length=4 * MAX_TEXT_CHARS,
        description='e.g. BRINGING(theme:"the mug",beneficiary:"me"); "" when the sentence is no command',
    )
    frames: list[dict[str, Any]] | None = Field(
        default=None, max_length=20, description='or the frames: [{"frame": "Bringing", "elements": {...}}]'
    )
    source: str = Field(default="text", max_length=40, description="text, voice, 3D view, ...")
    heard: str | None = Field(
        default=None,
        max_length=MAX_TEXT_CHARS,
        description="what speech recognition heard, where `text` corrects it",
    )


class CommandFeature(Feature):
    """Owns the parser (loaded in the background at start), the dialogue and the executor."""

    name = "dialogue"

    def __init__(
        self,
        runtime: ConsoleRuntime,
        *,
        parser: FrameParser | None = None,
        asr_engine: str = "pocketsphinx",
        vosk_model: Path | None = None,
        nlu_model: Path | None = None,
        data_dir: Path | None = None,
        nlu_corpus: Sequence[Path] = (),
        knowledge: Knowledge = "auto",
    ) -> None:
        """`asr_engine` / `vosk_model`: the recogniser of push-to-talk (created on first use);
        `nlu_model`: a frame-parser model directory instead of the shipped one; `data_dir`: where
        the command labels (annotations.sqlite) and a retrained parser (nlu-model/) are kept
        (None: labels in memory only, the retrained parser in a temporary directory);
        `nlu_corpus`: HuRIC directories / JSONL files the parser is retrained on, with the labels;
        `knowledge`: what the robot knows of the objects, the backend's truth or its semantic map
        (see :mod:`console.world_model`)."""
        self._runtime = runtime
        self._data_dir = data_dir
        self.annotations = AnnotationStore(data_dir / ANNOTATIONS_DB if data_dir is not None else ":memory:")
        self._nlu_corpus = tuple(nlu_corpus)
        self._retrain_lock = threading.Lock()
        self.retraining: dict[str, Any] = {"state": "idle" if nlu_corpus else "unavailable"}
        self._scratch: tempfile.TemporaryDirectory[str] | None = None
        # Features that know things (the semantic map, people) add their entities.
        self.world = ConsoleWorldModel(
            runtime.backend,
            sources=[lambda: [e for f in runtime.features for e in f.entities()]],
            semantic_map=lambda: next(
                (getattr(f, "map", None) for f in runtime.features if f.name == "semantic_map"), None
            ),
            knowledge=knowledge,
        )
        self.manager = DialogueManager(is_place=self._is_place)
        self.executor = TaskExecutor(runtime, self.world)
        self._parser = parser
        self._parser_ready = threading.Event()
        self._parser_error: str | None = None
        self._lock = threading.Lock()
        self._asr: AsrEngine | None = None
        self._asr_key: tuple[Any, ...] = ()
        self._asr_lm: dict[str, int] | None = None
        self._asr_refreshing = threading.Lock()  # held while a remake runs
        self._asr_closed = False
        self._asr_engine = asr_engine
        # pocketsphinx's domain LM takes the map's names and the labels; whisper and vosk keep the
        # engine they were made with (a model load; no LM to add sentences to)
        self._asr_adapts = asr_engine == "pocketsphinx"
        self._vosk_model = vosk_model
        self._nlu_model = nlu_model
        self._asr_lock = threading.Lock()
        self.log: list[dict[str, Any]] = []
        self._log_lock = threading.Lock()
        self._seq = 0
        if parser is not None:
            self._parser_ready.set()
        else:
            threading.Thread(target=self._load_parser, name="nlu-load", daemon=True).start()

    def _load_parser(self) -> None:
        try:
            from dialogue.nlu.parser import FrameParser, is_english_word

            self._parser = FrameParser.load(self._nlu_model)
            self._parser.parse("go to the kitchen")  # warm up spaCy
            is_english_word("go")  # and the word list unknown verbs are checked against
        except Exception as exc:
            self._parser_error = f"the command parser could not be loaded: {exc}"
            log.error(self._parser_error)
        finally:
            self._parser_ready.set()

    def handle(
        self, text: str, *, source: str = "text", frames: Sequence[CommandFrame] | None = None
    ) -> dict[str, Any]:
        """Understand and act on one utterance; the JSON body of POST /api/command. `frames`:
        what it means, as the operator says (a corrected label), acted on instead of a parse."""
        if is_stop(text):  # before anything that may wait: the parser may still be loading
            return self._stop(text, source)
        if frames is None:
            answered = self._answer_unparsed(text, source)
            if answered is not None:
                return answered
        with self._lock:
            entities = self.world.entities()
            if frames is None:
                assert self._parser is not None  # _answer_unparsed said why otherwise
                result = self._parser.parse(text, entities)  # the map settles "take X on Y" (goal or not)
                groundings = ground_result(result, entities)
            else:
                from dialogue.nlu.parser import ParseResult

                result = ParseResult(text=text, frames=tuple(frames))
                groundings = [ground_frame(f, entities) for f in frames]
            return self._act(text, source, result, groundings)

    def _answer_unparsed(self, text: str, source: str) -> dict[str, Any] | None:
        """The answer to what the parse has no frame for (the hand, the task, a repeat, the map as
        a whole), or to a parser that is not there; None when the text is for the parser."""
        if not self._parser_ready.wait(timeout=60):
            return {"frames": [], "cfr": "", "reply": "I am still starting up.", "actions": []}
        if asks_what_is_held(text):  # the robot's hand, not the map: the parse has no frame for it
            held = getattr(self._runtime.backend, "holding", None)
            return self._tell(
                text,
                source,
                "I am not holding anything." if held is None else f"I am holding the {held.name}.",
            )
        task = asks_what_doing(text)
        if task is not None:  # the robot's task ("are you busy": yes or no first)
            return self._tell(text, source, self.executor.doing(asked=task))
        if asks_to_repeat(text):  # "what did you say": the last reply, again
            said = next((e["reply"] for e in reversed(self.log) if e["reply"]), None)
            return self._tell(text, source, said or "I have not said anything yet.")
        kind = inventory_question(text)
        if kind is not None:  # "what rooms are there": the map as a whole
            return self._tell(text, source, self.executor.inventory(kind))
        if self._parser is None:
            return {"frames": [], "cfr": "", "reply": "I cannot understand commands right now.",
                    "actions": [], "error": self._parser_error}  # fmt: skip
        return None

    def _act(
        self, text: str, source: str, result: ParseResult, groundings: list[list[Grounding]]
    ) -> dict[str, Any]:
        """The dialogue's turn on a parse, and the robot's part in it (called with the lock held)."""
        turn = self.manager.respond(text, result.frames, unknown_verbs=result.unknown_verbs)
        actions: list[dict[str, str]] = []
        reply = turn.reply
        kind = turn.kind
        if turn.kind == "execute":
            plans = self.executor.plan_all(list(turn.frames))
            problems = [p.problem for p in plans if p.problem]
            first = next((k for k, p in enumerate(plans) if p.problem), None)
            element = None if first is None else plans[first].ask
            if first is not None and element is not None:
                # "Which can do you mean: ...?": nothing is done until the answer names one
                asked = plans[first]
                self.manager.ask(
                    asked.frame,
                    element,
                    before=tuple(p.frame for p in plans[:first]),
                    after=tuple(p.frame for p in plans[first + 1 :]),
                    suggestion=asked.suggestion,
                    question=str(asked.problem),
                )
                kind, reply, plans = "ask", str(asked.problem), []
                self._runtime.send(Say(text=reply), source="executor")
            elif any(p.chosen for p in plans):  # "something to drink": the reply names it
                reply = confirmation([p.frame for p in plans])
            elif plans and all(p.nothing_to_do for p in plans):  # "The lamp is already on."
                reply = " ".join(p.answer for p in plans if p.answer)
            if problems and element is None:
                reply = f"Sorry, {problems[0]}."
                done = confirmation([p.frame for p in plans[:first]])
                if any(p.frame.mood != "statement" for p in plans[:first]):  # done before the problem
                    reply = f"{done} But sorry, {problems[0]}."
                elif done:  # only acknowledged: "OK, a book is on the shelf. Sorry, ..."
                    reply = f"{done} {reply}"
            if plans:
                quiet = problems or all(p.nothing_to_do for p in plans)  # the answer is said
                self.executor.start(plans, announce=None if quiet else reply)
            for plan in plans:
                if plan.problem:  # the robot stops there: what follows is not done
                    break
                actions += [s.to_dict() for s in plan.steps]
                if plan.answer:
                    actions.append({"step": "answer", "command": "Say", "text": plan.answer})
        else:
            self._runtime.send(Say(text=reply), source="executor")
        frames = turn.frames or result.frames
        body: dict[str, Any] = {
            "text": text,
            "frames": [f.to_dict() for f in frames],
            "cfr": format_cfr(frames),
            "reply": reply,
            "actions": actions,
            "dialogue_state": kind,
            "groundings": [[g.to_dict() for g in frame] for frame in groundings],
        }
        if result.reason:
            body["reason"] = result.reason
        body["seq"] = self._record(text, source, reply, cfr=body["cfr"])
        if body["cfr"]:
            self._runtime.events.add("dialogue", f"understood: {body['cfr']}")
        return body

    def _is_place(self, phrase: str) -> bool:
        """Whether a phrase names a place of the map (a room, a piece of furniture) rather than
        a thing: "and the living room" after "is the mug in the kitchen" asks of the place."""
        grounding = ground_element("Goal", phrase, self.world.entities())
        entity = grounding.entity or next((e for e, _ in grounding.candidates), None)
        return entity is not None and entity.id.startswith(("area:", "furniture:", "place:"))

    def _record(self, text: str, source: str, reply: str, *, cfr: str = "", event: str | None = None) -> int:
        """One exchange into the dialogue log (the last 50) and the console's events; returns its
        sequence number (`seq`, also in /api/status: a page lists each exchange once, wherever it
        was said: typed, spoken, in the 3D view or in another tab)."""
        with self._log_lock:
            self._seq += 1
            self.log.append({"seq": self._seq, "source": source, "text": text, "cfr": cfr, "reply": reply})
            del self.log[:-50]
            seq = self._seq
        self._runtime.events.add("dialogue", event or f"operator ({source}): {text}")
        return seq

    def _tell(self, text: str, source: str, reply: str) -> dict[str, Any]:
        """Answer a question the parse has no frame for ("what are you holding")."""
        self._runtime.send(Say(text=reply), source="executor")
        seq = self._record(text, source, reply)
        return {"text": text, "frames": [], "cfr": "", "reply": reply, "dialogue_state": "social", "seq": seq,
                "actions": [{"step": "answer", "command": "Say", "text": reply}], "groundings": []}  # fmt: skip

    def _stop(self, text: str, source: str) -> dict[str, Any]:
        """A spoken or typed "stop": cancel the task (and any following), stop the base, drop
        an open question. The latching emergency stop stays the operator's button."""
        from robot_io.messages import Stop

        self.executor.cancel()
        self.manager.clear()
        self._runtime.send(Stop(reason=f"operator said {text.strip()!r}"), source="executor")
        reply = "Stopping."
        self._runtime.send(Say(text=reply), source="executor")
        seq = self._record(text, source, reply, event=f"operator ({source}): {text} -> stop")
        return {"text": text, "frames": [], "cfr": "", "reply": reply, "dialogue_state": "execute", "seq": seq,
                "actions": [{"step": "stop", "command": "Stop"}], "groundings": []}  # fmt: skip

    # --- voice: push-to-talk audio from the operator page --------------------------------

    def client_message(
        self, kind: str, message: dict[str, Any], session: dict[str, Any]
    ) -> dict[str, Any] | None:
        if kind == "audio_start":
            rate = message.get("sample_rate_hz", 16000)
            if not isinstance(rate, int) or not 8000 <= rate <= 48000:
                return {"type": "error", "detail": "sample_rate_hz must be an integer in 8000..48000"}
            session["audio"], session["audio_rate"], session["audio_samples"] = [], rate, 0
            return {"type": "audio", "state": "listening"}
        if kind == "audio":
            if "audio" not in session:
                return {"type": "error", "detail": "send audio_start first"}
            try:
                chunk = np.frombuffer(base64.b64decode(message["pcm16_b64"], validate=True), dtype="<i2")
            except (KeyError, ValueError, TypeError) as exc:
                return {"type": "error", "detail": f"bad audio chunk: {exc}"}
            session["audio_samples"] += chunk.size
            if session["audio_samples"] > MAX_UTTERANCE_S * session["audio_rate"]:
                session.pop("audio")
                return {"type": "error", "detail": f"utterance longer than {MAX_UTTERANCE_S} s; dropped"}
            session["audio"].append(chunk)
            return {"type": "audio", "state": "listening", "samples": session["audio_samples"]}
        if kind == "audio_end":
            chunks = session.pop("audio", None)
            if not chunks:
                return {"type": "error", "detail": "no audio received"}
            heard = self.transcribe(np.concatenate(chunks), session["audio_rate"])
            if not heard:
                return {"type": "command", "heard": "", "frames": [], "cfr": "", "actions": [],
                        "reply": "Sorry, I did not hear anything."}  # fmt: skip
            return {"type": "command", "heard": heard, **self.handle(heard, source="voice")}
        return None

    #: the most labelled sentences the recogniser's LM takes (the newest; HuRIC has 527 commands)
    ASR_LABEL_SENTENCES = 5000

    def transcribe(self, samples: np.ndarray, sample_rate_hz: int) -> str:
        """Speech to text with the console's ASR engine (see :meth:`_recogniser`)."""
        with self._asr_lock:
            result = self._recogniser().transcribe(samples, sample_rate_hz)
        self._runtime.events.add(
            "dialogue", f"heard ({result.engine}, rtf {result.rtf:.2f}): {result.text!r}"
        )
        return result.text.strip()

    def _expected(self) -> tuple[tuple[Any, ...], tuple[str, ...]]:
        """What the recogniser should expect now: (a key that changes with it, the map's names).
        The key is the names and the labels' revision where the engine adapts; () otherwise."""
        names = tuple(sorted({n for e in self.world.entities() for n in e.lexical_references if n.isascii()}))
        return ((names, self.annotations.revision()) if self._asr_adapts else ()), names

    def _make_recogniser(self, names: tuple[str, ...]) -> tuple[AsrEngine, dict[str, int]]:
        from dialogue.asr.registry import create_engine

        sentences = self.annotations.sentences(limit=self.ASR_LABEL_SENTENCES) if self._asr_adapts else []
        engine = create_engine(
            self._asr_engine, extra_names=names, extra_sentences=sentences, vosk_model=self._vosk_model
        )
        return engine, {"names": len(names), "label_sentences": len(sentences)}

    def _recogniser(self) -> AsrEngine:
        """The push-to-talk recogniser (call with ``_asr_lock`` held). Made on first use; for
        pocketsphinx, made again when what its domain LM should expect has changed: the map's
        names (a newly found object) or the labelled sentences (an operator's correction of what
        it misheard: the same command is expected the next time). The remake runs in the
        background (:meth:`_refresh_recogniser`, also started when a label is saved), so an
        utterance never waits for it: the one that notices a change is decoded as before."""
        if self._asr is None:
            key, names = self._expected()
            self._asr, self._asr_lm = self._make_recogniser(names)
            self._asr_key = key
        elif self._asr_adapts and self._expected()[0] != self._asr_key:
            self._refresh_recogniser()
        return self._asr

    def _refresh_recogniser(self) -> None:
        """Remake a pocketsphinx recogniser already in use if what it should expect changed, in a
        thread of its own: built outside ``_asr_lock``, swapped in under it, between utterances."""
        if self._asr is None or not self._asr_adapts:
            return
        if not self._asr_refreshing.acquire(blocking=False):
            return  # one is running; it looks again before it ends

        def refresh() -> None:
            try:
                while not self._asr_closed:  # once more if it changed again while the LM was built
                    key, names = self._expected()
                    if key == self._asr_key:
                        return
                    engine, lm = self._make_recogniser(names)
                    with self._asr_lock:
                        if self._asr_closed:  # the console closed meanwhile
                            engine.close()
                            return
                        old, self._asr, self._asr_key, self._asr_lm = self._asr, engine, key, lm
                    if old is not None:
                        old.close()
                    self._runtime.events.add(
                        "dialogue",
                        f"recogniser rebuilt: {lm['names']} names, {lm['label_sentences']} labelled sentences",
                    )
            except Exception as exc:  # the old engine stays; the next utterance tries again
                if not self._asr_closed:
                    log.warning("could not rebuild the recogniser: %s", exc)
            finally:
                self._asr_refreshing.release()

        threading.Thread(target=refresh, name="asr-refresh", daemon=True).start()

    def status(self) -> dict[str, Any]:
        return {
            "ready": self._parser is not None,
            "asr_engine": self._asr_engine,
            "asr_lm": dict(self._asr_lm) if self._asr_lm is not None else None,
            "nlu_model": str(self._nlu_model) if self._nlu_model is not None else "shipped",
            "knowledge": self.world.objects_from,
            "busy": self.executor.current is not None,
            "task": self.executor.current,
            "last_result": self.executor.last_result,
            "log": self.log[-10:],
            "annotations": self.annotations.count(),
            "retrain": dict(self.retraining),
        }

    # --- retraining the parser on the labels ----------------------------------------------

    RETRAIN_TIMEOUT_S = 1800

    def retrain(self) -> dict[str, Any]:
        """Start training a parser on the corpus (`nlu_corpus`), the packaged supplement and every
        label; the console uses it once it is trained (see :meth:`_retrain`). RetrainError when
        there is no corpus to train on or a training is running."""
        if not self._nlu_corpus:
            raise RetrainError(
                "the console was started without a corpus to retrain on: hri run --nlu-corpus "
                "../shared/data/huric/en (or export the labels and run hri nlu train)"
            )
        with self._retrain_lock:
            if self.retraining["state"] == "training":
                raise RetrainError("the parser is being retrained already")
            labels = self.annotations.labels()
            self.retraining = {"state": "training", "labels": len(labels), "started_s": time.time()}
        threading.Thread(target=self._retrain, args=(labels,), name="nlu-retrain", daemon=True).start()
        self._runtime.events.add("dialogue", f"retraining the parser with {len(labels)} labels")
        return dict(self.retraining)

    def _retrain(self, labels: list[CommandLabel]) -> None:
        """Train in a child process under nice (in this process, a 30 s training left a 10 ms
        ticker thread waiting up to 311 ms: longer than the teleop watchdog's 300 ms); then load
        the model, check it on the labels (how many it now parses as labelled: a fit, not an
        accuracy), swap it in, and keep it in ``<data dir>/nlu-model``."""
        from dialogue.nlu.parser import DEFAULT_MODEL_DIR, FrameParser

        started = time.monotonic()
        root = self._model_root()
        new_dir, final = root / "nlu-model.new", root / "nlu-model"
        try:
            shutil.rmtree(new_dir, ignore_errors=True)
            # the operators' words: a file only this user reads (mkstemp), gone after the training
            fd, name = tempfile.mkstemp(prefix="nlu-labels-", suffix=".jsonl", dir=root)
            labels_file = Path(name)
            try:
                with os.fdopen(fd, "w", encoding="utf-8") as f:
                    f.write(self.annotations.to_jsonl(labels))
                corpus = [str(c) for c in self._nlu_corpus] + ([str(labels_file)] if labels else [])
                like = self._nlu_model if self._nlu_model is not None else DEFAULT_MODEL_DIR  # its settings
                args = ["nlu", "train", "--out", str(new_dir), "--like", str(like)]
                args += [a for c in corpus for a in ("--corpus", c)]
                # nice in the child itself: preexec_fn is not safe in a process with threads
                done = subprocess.run(
                    [sys.executable, "-c", "import os; os.nice(10); from console.cli import main; main()", *args],
                    capture_output=True, text=True, timeout=self.RETRAIN_TIMEOUT_S,
                )  # fmt: skip
            finally:
                labels_file.unlink(missing_ok=True)
            if done.returncode != 0:
                tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
                raise RuntimeError(f"hri nlu train exited {done.returncode}: {' / '.join(tail)}")
            parser = FrameParser.load(new_dir)
            before = self._fits(self._parser, labels)
            after = self._fits(parser, labels)
            with self._lock:  # no command is half-parsed by the old one and acted on by the new
                if final.exists():
                    shutil.rmtree(final)
                new_dir.rename(final)  # the parser has read its files: the directory's name may change
                parser.model_dir = final
                self._parser = parser
                self._nlu_model = final
            seconds = round(time.monotonic() - started, 1)
            self.retraining = {"state": "done", "labels": len(labels), "seconds": seconds,
                               "labels_fit_before": before, "labels_fit_after": after, "model": str(final)}  # fmt: skip
            self._runtime.events.add(
                "dialogue",
                f"parser retrained in {seconds} s with {len(labels)} labels, now in use: it parses {after} of "
                f"them as labelled (the previous one {before}); kept in {final} (hri run --nlu-model {final})",
            )
        except Exception as exc:  # the old parser stays in use
            shutil.rmtree(new_dir, ignore_errors=True)
            self.retraining = {"state": "failed", "labels": len(labels), "detail": str(exc)}
            self._runtime.events.add("dialogue", f"retraining the parser failed: {exc}")
            log.warning("retraining the parser failed: %s", exc)

    def _model_root(self) -> Path:
        if self._data_dir is not None:
            self._data_dir.mkdir(parents=True, exist_ok=True)
            return self._data_dir
        if self._scratch is None:
            self._scratch = tempfile.TemporaryDirectory(prefix="hri-nlu-")
        return Path(self._scratch.name)

    @staticmethod
    def _fits(parser: FrameParser | None, labels: list[CommandLabel]) -> int:
        """How many labels `parser` parses exactly as labelled (their frames, in the map given)."""
        if parser is None:
            return 0
        return sum(
            list(parser.parse(lab.command.text, list(lab.command.entities)).frames)
            == lab.command.command_frames()
            for lab in labels
        )

    @staticmethod
    def frames_as_said(text: str, cfr: str) -> list[CommandFrame]:
        """The frames of a CFR line, checked against the text (AnnotationError if they are not its
        words), each with the word that evokes it as its lexical unit (the replies use it)."""
        from dialogue.nlu.data import annotate

        frames = _cfr_frames(cfr)
        try:
            command = annotate(text, frames)
        except ValueError as exc:
            raise AnnotationError(str(exc)) from None
        return [
            CommandFrame(
                f.frame,
                f.items,
                lexical_unit=command.text[a.lexical_unit[0][0] : a.lexical_unit[0][1]]
                if a.lexical_unit
                else "",
            )
            for f, a in zip(frames, command.frames, strict=True)
        ]

    def annotate(self, body: AnnotationRequest) -> dict[str, Any]:
        """Store what a command should have been understood as (AnnotationError if it does not fit
        the sentence), with what the parser says of it now and the map it is said in."""
        if (body.cfr is None) == (body.frames is None):
            raise AnnotationError(
                "give the frames either as 'cfr' (a CFR line) or as 'frames' (JSON), not both"
            )
        if body.cfr is not None:
            frames = _cfr_frames(body.cfr)
        else:
            try:
                frames = [CommandFrame.from_dict(d) for d in body.frames or ()]
            except ValueError as exc:
                raise AnnotationError(str(exc)) from None
        entities = list(self.world.entities())
        parsed: tuple = ()
        if self._parser is not None:
            with self._lock:
                parsed = self._parser.parse(body.text, entities).frames
        label = self.annotations.add(
            body.text, frames, parsed=parsed, source=body.source, entities=entities, heard=body.heard
        )
        what = "confirmed" if not label.to_dict()["corrected"] else "corrected"
        self._runtime.events.add(
            "dialogue", f"label #{label.id} ({what}): {label.command.text} -> {label.cfr or 'no frame'}"
        )
        self._refresh_recogniser()
        return label.to_dict()

    def router(self, require_token: Callable[..., None]) -> APIRouter:
        from fastapi import APIRouter, Depends, HTTPException, Query

        router = APIRouter()

        @router.post("/api/tts", dependencies=[Depends(require_token)], response_class=Response)
        def tts(body: CommandRequest) -> Response:
            """The robot's voice for ``text`` as a WAV file (espeak-ng), for the console to play."""
            from dialogue.tts import EspeakTts, TtsError

            try:
                return Response(EspeakTts().wav(body.text), media_type="audio/wav")
            except TtsError as exc:
                raise HTTPException(status_code=422, detail=str(exc)) from exc

        @router.post("/api/command", dependencies=[Depends(require_token)])
        def command(body: CommandBody) -> dict[str, Any]:
            """Parse, ground and execute an English command; returns frames, CFR, reply, actions.
            With ``cfr``, the frames given are acted on instead of the parse (they must be words of
            the text)."""
            if body.cfr is None:
                return self.handle(body.text)
            try:
                frames = self.frames_as_said(body.text, body.cfr)
            except AnnotationError as exc:
                raise HTTPException(status_code=422, detail=str(exc)) from None
            return self.handle(body.text, frames=frames)

        @router.post("/api/annotations/commands", dependencies=[Depends(require_token)], status_code=201)
        def add_label(body: AnnotationRequest) -> dict[str, Any]:
            """Label a command with the frames it should be understood as (a training example)."""
            try:
                return self.annotate(body)
            except AnnotationError as exc:
                raise HTTPException(status_code=422, detail=str(exc)) from None

        @router.post("/api/nlu/retrain", dependencies=[Depends(require_token)], status_code=202)
        def retrain() -> dict[str, Any]:
            """Retrain the parser on the corpus and the labels; /api/status's ``dialogue.retrain``
            says how it goes (training, done with how many labels it fits, or failed: why)."""
            try:
                return self.retrain()
            except RetrainError as exc:
                raise HTTPException(status_code=409, detail=str(exc)) from None

        @router.get("/api/annotations/commands", dependencies=[Depends(require_token)])
        def list_labels(limit: int = Query(50, ge=1, le=1000)) -> dict[str, Any]:
            """The newest labels: ``{"count": all of them, "items": [...]}``."""
            return {
                "count": self.annotations.count(),
                "items": [x.to_dict() for x in self.annotations.labels(limit=limit)],
            }

        @router.get("/api/annotations/commands/export", dependencies=[Depends(require_token)])
        def export_labels(format: str = Query("jsonl", pattern="^(jsonl|huric)$")) -> Response:
            """Every label as JSONL (``hri nlu train --corpus F.jsonl``) or a zip of HuRIC files."""
            if format == "jsonl":
                return Response(self.annotations.to_jsonl(), media_type="application/x-ndjson",
                                headers={"Content-Disposition": 'attachment; filename="command-labels.jsonl"'})  # fmt: skip
            return Response(self.annotations.to_huric_zip(), media_type="application/zip",
                            headers={"Content-Disposition": 'attachment; filename="command-labels-huric.zip"'})  # fmt: skip

        @router.delete(
            "/api/annotations/commands/{label_id}", dependencies=[Depends(require_token)], status_code=204
        )
        def delete_label(label_id: int) -> Response:
            """Remove one label."""
            if not self.annotations.delete(label_id):
                raise HTTPException(status_code=404, detail=f"no label {label_id}")
            self._refresh_recogniser()
            return Response(status_code=204)

        return router

    def panel(self, server: viser.ViserServer) -> DialogueLog:
        return DialogueLog(server.gui, self)

    def controls(self, gui: viser.GuiApi) -> CommandBox:
        return CommandBox(gui, self)

    def close(self) -> None:
        self.executor.cancel()
        with self._asr_lock:
            self._asr_closed = True  # a remake running now is dropped, not swapped in
            if self._asr is not None:
                self._asr.close()
        self.annotations.close()
        if self._scratch is not None:
            self._scratch.cleanup()


class CommandBox:
    """A command box in one unlocked tab of the 3D view."""

    def __init__(self, gui: viser.GuiApi, feature: CommandFeature) -> None:
        self._feature = feature
        with gui.add_folder("Command", order=4):
            self.text = gui.add_text("Say", initial_value="", hint="e.g. bring me the coffee mug")
            self.send = gui.add_button("Send command")
        self.send.on_click(lambda _event: self._submit())

    def _submit(self) -> None:
        text = self.text.value.strip()
        if text:
            self.text.value = ""  # type: ignore[misc]  # viser declares the setter on a subclass
            self._feature.handle(text, source="3D view")

    def refresh(self) -> None:
        pass


class DialogueLog:
    """The dialogue log, for everyone who sees the 3D view."""

    def __init__(self, gui: viser.GuiApi, feature: CommandFeature) -> None:
        self._feature = feature
        with gui.add_folder("Dialogue", order=5):
            self.log = gui.add_markdown("")
        self._shown = 0

    def refresh(self) -> None:
        log = self._feature.log
        if len(log) == self._shown:
            return
        self._shown = len(log)
        lines = [
            f"- **you:** {e['text']}  \n  `{e['cfr'] or '—'}`  \n  **robot:** {e['reply']}" for e in log[-4:]
        ]
        self.log.content = "\n".join(reversed(lines))
