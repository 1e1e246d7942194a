"""Command labels: the operator corrects or confirms what the parser understood, the label goes
to a real SQLite file, is exported as JSONL / HuRIC, and a model trained on it understands the
command as labelled (in the console, via --nlu-model)."""

from __future__ import annotations

import io
import json
import os
import sqlite3
import stat
import time
import zipfile
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from console import annotations as annotations_mod
from console.annotations import AnnotationError, AnnotationStore
from console.api import create_api
from console.command_feature import CommandFeature
from console.runtime import ConsoleRuntime
from dialogue.frames import CommandFrame, parse_cfr
from dialogue.grounding import Entity
from dialogue.huric import read_hrc
from dialogue.nlu.data import from_huric, load_annotated, read_jsonl

TOKEN = "annotations-test-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
MUG = Entity("mug_1", "Mug", ("coffee mug", "mug"), (1.5, -0.5, 0.8))


def test_labels_persist_in_a_wal_file_only_this_user_reads(tmp_path: Path) -> None:
    path = tmp_path / "annotations.sqlite"
    with AnnotationStore(path) as store:
        label = store.add(
            "could you bring me the mug",
            parse_cfr('BRINGING(beneficiary:"me",theme:"the mug")'),
            parsed=parse_cfr('TAKING(theme:"the mug")'),
            source="voice",
            entities=[MUG],
        )
        assert label.id == 1 and label.to_dict()["corrected"] is True
        store.add(
            "go to the kitchen",
            parse_cfr('MOTION(goal:"to the kitchen")'),
            parsed=parse_cfr('MOTION(goal:"to the kitchen")'),
        )
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    with sqlite3.connect(path) as conn:
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    with AnnotationStore(path) as store:  # reopened: nothing acknowledged was lost
        labels = store.labels()
        assert [lab.id for lab in labels] == [2, 1]  # newest first
        first = labels[1]
        assert first.source == "voice" and first.parsed_cfr == 'TAKING(theme:"the mug")'
        assert first.cfr == 'BRINGING(beneficiary:"me",theme:"the mug")'
        assert first.command.entities == (MUG,)  # the map the command was given in
        assert labels[0].to_dict()["corrected"] is False  # a confirmation
        assert labels[0].heard is None and labels[1].heard is None
        assert store.delete(1) and not store.delete(1)
        assert store.count() == 1


def test_frames_that_do_not_fit_the_sentence_are_refused(tmp_path: Path) -> None:
    with AnnotationStore(tmp_path / "a.sqlite") as store:
        with pytest.raises(AnnotationError, match=r"unknown frame 'Bringin' \(did you mean Bringing\?\)"):
            store.add("bring the mug", parse_cfr('BRINGIN(theme:"the mug")'))
        with pytest.raises(AnnotationError, match=r"'Sough_entity' \(did you mean Sought_entity\?\)"):
            store.add("find the mug", parse_cfr('LOCATING(sough_entity:"the mug")'))
        with pytest.raises(
            AnnotationError, match=r'Motion\.Goal: "to the bathroom" is not words of the sentence'
        ):
            store.add("go to the kitchen", parse_cfr('MOTION(goal:"to the bathroom")'))
        with pytest.raises(AnnotationError, match="unknown frame 'Flying'"):
            store.add("go to the kitchen", parse_cfr('FLYING(goal:"to the kitchen")'))
        with pytest.raises(AnnotationError, match="unknown frame element 'Speedy'"):
            store.add("go to the kitchen", parse_cfr('MOTION(speedy:"to the kitchen")'))
        with pytest.raises(AnnotationError, match="empty"):
            store.add("   ", [])
        assert store.count() == 0  # nothing half-written
        label = store.add("hello robot", [])  # "no command here" is a label too
        assert label.cfr == "" and label.command.frames == ()


def test_the_store_is_bounded_and_a_foreign_file_is_a_clear_error(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(annotations_mod, "MAX_LABELS", 2)
    with AnnotationStore(tmp_path / "a.sqlite") as store:
        store.add("go to the kitchen", parse_cfr('MOTION(goal:"to the kitchen")'))
        store.add("go to the bathroom", parse_cfr('MOTION(goal:"to the bathroom")'))
        with pytest.raises(AnnotationError, match="holds 2 labels already"):
            store.add("go to the bedroom", parse_cfr('MOTION(goal:"to the bedroom")'))
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database" * 100)
    with pytest.raises(AnnotationError, match="not an annotations database"):
        AnnotationStore(junk)


def test_exports_read_back_as_the_labels(tmp_path: Path) -> None:
    cases = {
        "take the box on the table on the couch": 'BRINGING(theme:"the box on the table",goal:"on the couch")',
        "please pick the mug up": 'TAKING(theme:"the mug")',
        "go to the kitchen and then bring it to me": 'MOTION(goal:"to the kitchen")#BRINGING(theme:"it",beneficiary:"to me")',
        "veer to the left": 'CHANGE_DIRECTION(direction:"to the left")',
    }
    with AnnotationStore(tmp_path / "a.sqlite") as store:
        for text, cfr in cases.items():
            store.add(text, parse_cfr(cfr), entities=[MUG])
        assert store.export(tmp_path / "labels.jsonl") == 4
        assert store.export(tmp_path / "hrc", fmt="huric") == 4
        archive = zipfile.ZipFile(io.BytesIO(store.to_huric_zip()))
    jsonl = read_jsonl(tmp_path / "labels.jsonl")
    assert {c.text: c.command_frames() for c in jsonl} == {t: parse_cfr(c) for t, c in cases.items()}
    assert all(c.group == "console" for c in jsonl)
    assert (
        json.loads((tmp_path / "labels.jsonl").read_text().splitlines()[1])["frames"][0]["lexical_unit"]
        == "pick"
    )
    files = sorted((tmp_path / "hrc").glob("*.hrc"))
    assert [f.name for f in files] == ["console-1.hrc", "console-2.hrc", "console-3.hrc", "console-4.hrc"]
    assert sorted(archive.namelist()) == [f"console/{f.name}" for f in files]
    first = read_hrc(files[0])
    frame = first.command.frames[0]
    assert first.command.text_of(frame.lexical_unit) == "take"
    theme = next(e for e in frame.elements if e.type == "Theme")
    assert first.command.token(theme.semantic_head).surface == "box"  # the head HuRIC would mark
    goal = next(e for e in frame.elements if e.type == "Goal")
    assert first.command.token(goal.semantic_head).surface == "couch"  # a PP's head is its object
    assert first.entities[0].lexical_references == ("coffee mug", "mug")
    commands = load_annotated([tmp_path / "hrc"])
    assert {c.text: c.command_frames() for c in commands} == {t: parse_cfr(c) for t, c in cases.items()}
    second = read_hrc(files[1]).command
    assert second.text_of(second.frames[0].lexical_unit) == "pick up"  # the verb and its particle
    assert len(from_huric(read_hrc(files[1])).frames[0].lexical_unit) == 2  # two runs of words


@pytest.fixture(scope="module")
def shared_parser():
    from dialogue.nlu.parser import FrameParser

    return FrameParser.load()


def _console(tmp_path: Path, parser=None, **kwargs):
    runtime = ConsoleRuntime.from_name("sim", image_size=(64, 48), camera_rate_hz=2.0, seed=3)
    feature = CommandFeature(runtime, parser=parser, data_dir=tmp_path, **kwargs)
    runtime.add_feature(feature)
    return runtime, feature


def test_the_api_labels_commands_with_the_token(tmp_path: Path, shared_parser) -> None:
    runtime, feature = _console(tmp_path, shared_parser)
    client = TestClient(create_api(runtime, token=TOKEN))
    body = {"text": "take the mug to the kitchen", "cfr": 'BRINGING(theme:"the mug",goal:"to the kitchen")'}
    assert client.post("/api/annotations/commands", json=body).status_code == 401
    assert client.get("/api/annotations/commands").status_code == 401
    assert client.get("/api/annotations/commands/export").status_code == 401
    assert client.delete("/api/annotations/commands/1").status_code == 401

    response = client.post("/api/annotations/commands", json=body, headers=AUTH)
    assert response.status_code == 201, response.text
    label = response.json()
    assert label["id"] == 1 and label["cfr"] == body["cfr"] and label["source"] == "text"
    assert label["parsed_cfr"] == shared_parser.parse(body["text"], feature.world.entities()).cfr
    as_json = {
        "text": "where is the mug",
        "frames": [{"frame": "Being_located", "elements": {"Theme": "the mug"}}],
    }
    assert client.post("/api/annotations/commands", json=as_json, headers=AUTH).status_code == 201

    def refused(payload: dict) -> str:
        r = client.post("/api/annotations/commands", json=payload, headers=AUTH)
        assert r.status_code == 422, r.text
        return json.dumps(r.json()["detail"])

    assert "not words of the sentence" in refused({"text": "go to the kitchen", "cfr": 'MOTION(goal:"home")'})
    assert "expected" in refused({"text": "go to the kitchen", "cfr": "MOTION(goal:kitchen"})
    assert "either as 'cfr'" in refused({"text": "go home"})
    assert "either as 'cfr'" in refused({**as_json, "cfr": ""})
    assert "not a frame object" in refused({"text": "go home", "frames": [{"elements": {}}]})
    refused({"text": "x" * 5000, "cfr": ""})  # oversized
    refused({"text": "go", "cfr": "", "extra": 1})  # unknown field

    misheard = {"text": "bring me the cup", "cfr": 'BRINGING(beneficiary:"me",theme:"the cup")', "source": "voice",
                "heard": "bring me the cop"}  # fmt: skip
    label3 = client.post("/api/annotations/commands", json=misheard, headers=AUTH).json()
    assert label3["heard"] == "bring me the cop" and label3["text"] == "bring me the cup"
    assert client.delete(f"/api/annotations/commands/{label3['id']}", headers=AUTH).status_code == 204

    listed = client.get("/api/annotations/commands", headers=AUTH).json()
    assert listed["count"] == 2 and [x["id"] for x in listed["items"]] == [2, 1]
    assert runtime.status()["dialogue"]["annotations"] == 2
    what = "confirmed" if label["parsed_cfr"] == body["cfr"] else "corrected"
    assert any(f"label #1 ({what}): take the mug" in e.text for e in runtime.events.since(0)[1])

    exported = client.get("/api/annotations/commands/export?format=jsonl", headers=AUTH)
    assert exported.headers["content-type"].startswith("application/x-ndjson")
    lines = [json.loads(x) for x in exported.text.splitlines()]
    assert [x["text"] for x in lines] == ["take the mug to the kitchen", "where is the mug"]
    huric = client.get("/api/annotations/commands/export?format=huric", headers=AUTH)
    assert huric.headers["content-type"] == "application/zip"
    assert sorted(zipfile.ZipFile(io.BytesIO(huric.content)).namelist()) == [
        "console/console-1.hrc",
        "console/console-2.hrc",
    ]
    assert client.get("/api/annotations/commands/export?format=xml", headers=AUTH).status_code == 422

    assert client.delete("/api/annotations/commands/1", headers=AUTH).status_code == 204
    assert client.delete("/api/annotations/commands/1", headers=AUTH).status_code == 404
    feature.close()
    with AnnotationStore(tmp_path / "annotations.sqlite") as store:  # on disk, as acknowledged
        assert [lab.command.text for lab in store.labels()] == ["where is the mug"]


def test_a_model_trained_on_the_labels_understands_as_labelled(tmp_path: Path, shared_parser) -> None:
    """The loop an operator runs: label in the console, export, train, start the console with
    --nlu-model. A small model on the labels alone, so that the test trains in a second."""
    from dialogue.nlu import train_parser

    runtime, feature = _console(tmp_path, shared_parser)
    client = TestClient(create_api(runtime, token=TOKEN))
    labels = {
        "veer to the left": 'CHANGE_DIRECTION(direction:"to the left")',
        "veer to the right": 'CHANGE_DIRECTION(direction:"to the right")',
        "go to the kitchen": 'MOTION(goal:"to the kitchen")',
        "go to the bathroom": 'MOTION(goal:"to the bathroom")',
        "bring me the mug": 'BRINGING(beneficiary:"me",theme:"the mug")',
        "bring the book to me": 'BRINGING(theme:"the book",beneficiary:"to me")',
    }
    for text, cfr in labels.items():
        assert (
            client.post(
                "/api/annotations/commands", json={"text": text, "cfr": cfr}, headers=AUTH
            ).status_code
            == 201
        )
    (tmp_path / "labels.jsonl").write_text(client.get("/api/annotations/commands/export", headers=AUTH).text)
    feature.close()
    model = train_parser([tmp_path / "labels.jsonl"], tmp_path / "model", 0, supplement=False)

    runtime2, feature2 = _console(tmp_path / "second", nlu_model=model)
    assert feature2._parser_ready.wait(60) and feature2._parser is not None
    assert feature2.status()["nlu_model"] == str(model)
    assert feature2._parser.parse("veer to the right").frames == (
        CommandFrame("Change_direction", {"Direction": "to the right"}),
    )
    client2 = TestClient(create_api(runtime2, token=TOKEN))
    reply = client2.post("/api/command", json={"text": "veer to the left"}, headers=AUTH).json()
    assert reply["cfr"] == 'CHANGE_DIRECTION(direction:"to the left")'
    feature2.close()


def test_a_command_can_be_acted_on_as_labelled(tmp_path: Path, shared_parser) -> None:
    """POST /api/command with "cfr": the operator's frames instead of the parse ("Save and do")."""
    runtime, feature = _console(tmp_path, shared_parser)
    runtime.start()
    try:
        client = TestClient(create_api(runtime, token=TOKEN))
        text = "could you fetch the book for me"
        body = client.post(
            "/api/command", json={"text": text, "cfr": 'BEING_LOCATED(theme:"the book")'}, headers=AUTH
        ).json()
        assert body["cfr"] == 'BEING_LOCATED(theme:"the book")'
        answer = next(a for a in body["actions"] if a["step"] == "answer")
        assert answer["text"].startswith("The book is on the bookshelf")
        refused = client.post(
            "/api/command", json={"text": text, "cfr": 'BRINGING(theme:"the mug")'}, headers=AUTH
        )
        assert refused.status_code == 422 and "is not words of the sentence" in refused.json()["detail"]
        assert (
            client.post("/api/command", json={"text": text, "cfr": "BRINGING("}, headers=AUTH).status_code
            == 422
        )
        assert client.post("/api/tts", json={"text": "hello", "cfr": ""}, headers=AUTH).status_code == 422
        frames = feature.frames_as_said("please open the fridge", 'CLOSURE(container_portal:"the fridge")')
        assert frames[0].lexical_unit == "open"  # the replies say "I will open the fridge"
    finally:
        feature.close()
        runtime.stop()


def _wait_retrained(feature: CommandFeature, timeout_s: float = 240) -> dict:
    import time

    deadline = time.monotonic() + timeout_s
    while feature.retraining["state"] == "training" and time.monotonic() < deadline:
        time.sleep(0.2)
    return feature.retraining


def test_retrain_in_the_console_swaps_in_a_parser_that_learnt_the_labels(
    tmp_path: Path, shared_parser
) -> None:
    """The Dialogue log's Retrain: the corpus given with --nlu-corpus, the supplement and the
    labels, trained in a child process; the new parser is in use and kept in the data dir."""
    corpus = tmp_path / "corpus.jsonl"
    corpus.write_text(
        "".join(
            json.dumps({"text": t, "frames": [{"frame": f, "elements": e}]}) + "\n"
            for t, f, e in [
                ("go to the kitchen", "Motion", {"Goal": "to the kitchen"}),
                ("bring me the mug", "Bringing", {"Beneficiary": "me", "Theme": "the mug"}),
            ]
        )
    )
    runtime, feature = _console(tmp_path / "data", shared_parser, nlu_corpus=[corpus])
    client = TestClient(create_api(runtime, token=TOKEN))
    assert client.post("/api/nlu/retrain").status_code == 401
    for text in ("veer to the left", "veer to the right", "veer to your left"):
        cfr = f'CHANGE_DIRECTION(direction:"{text.removeprefix("veer ")}")'
        assert (
            client.post(
                "/api/annotations/commands", json={"text": text, "cfr": cfr}, headers=AUTH
            ).status_code
            == 201
        )
    started = client.post("/api/nlu/retrain", headers=AUTH)
    assert (
        started.status_code == 202 and started.json()["state"] == "training" and started.json()["labels"] == 3
    )
    again = client.post("/api/nlu/retrain", headers=AUTH)
    assert again.status_code == 409 and "already" in again.json()["detail"]
    state = _wait_retrained(feature)
    assert state["state"] == "done", state
    assert state["labels_fit_after"] == 3 and state["labels_fit_before"] <= 3
    assert runtime.status()["dialogue"]["retrain"]["state"] == "done"
    kept = tmp_path / "data" / "nlu-model"
    assert state["model"] == str(kept) and (kept / "model.json").is_file()
    assert feature.status()["nlu_model"] == str(kept)
    assert feature._parser is not shared_parser
    assert feature._parser.parse("veer to the left").frames == (
        CommandFrame("Change_direction", {"Direction": "to the left"}),
    )
    assert any("parser retrained in" in e.text for e in runtime.events.since(0)[1])
    assert not list((tmp_path / "data").glob("nlu-labels-*"))  # the labels' words are not left lying about
    feature.close()


def test_retrain_without_a_corpus_or_with_a_bad_one_says_why(tmp_path: Path, shared_parser) -> None:
    runtime, feature = _console(tmp_path / "a", shared_parser)
    client = TestClient(create_api(runtime, token=TOKEN))
    refused = client.post("/api/nlu/retrain", headers=AUTH)
    assert refused.status_code == 409 and "--nlu-corpus" in refused.json()["detail"]
    feature.close()
    bad = tmp_path / "bad.jsonl"
    bad.write_text("this is not JSON\n")
    runtime, feature = _console(tmp_path / "b", shared_parser, nlu_corpus=[bad])
    assert feature.retrain()["state"] == "training"
    state = _wait_retrained(feature)
    assert state["state"] == "failed" and "not JSON" in state["detail"], state
    assert feature._parser is shared_parser  # the old parser stays in use
    assert not (tmp_path / "b" / "nlu-model").exists()
    feature.close()


def _push_to_talk(client: TestClient, text: str) -> dict:
    """Say `text` (espeak-ng) through the operator page's push-to-talk protocol; the reply."""
    import base64

    import numpy as np

    from dialogue.tts import EspeakTts

    audio = EspeakTts().synthesize(text)
    pcm = np.asarray(audio.samples, dtype="<i2").tobytes()
    with client.websocket_connect("/api/events", headers=AUTH) as ws:
        ws.send_json({"type": "audio_start", "sample_rate_hz": audio.sample_rate_hz})
        ws.send_json({"type": "audio", "pcm16_b64": base64.b64encode(pcm).decode()})
        ws.send_json({"type": "audio_end"})
        for _ in range(100):
            message = ws.receive_json()
            if message["type"] in ("command", "error"):
                return message
    raise AssertionError("no reply to push-to-talk")


def _wait_lm(feature: CommandFeature, label_sentences: int, timeout_s: float = 30) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        lm = feature.status()["asr_lm"]
        if lm is not None and lm["label_sentences"] == label_sentences:
            return lm
        time.sleep(0.05)
    raise AssertionError(f"the recogniser's LM did not take {label_sentences} labelled sentences")


def test_a_labelled_sentence_is_heard_right_the_next_time(tmp_path: Path, shared_parser) -> None:
    """The recogniser's domain LM takes the labels' sentences: a command misheard, then labelled
    with what was said, is heard as said the next time; a deleted label leaves the LM again."""
    said = "bring the banana to granny annie"  # "granny annie" is in neither HuRIC nor the home
    runtime, feature = _console(tmp_path, shared_parser)
    runtime.start()
    try:
        client = TestClient(create_api(runtime, token=TOKEN))
        first = _push_to_talk(client, said)
        assert first["type"] == "command" and first["heard"] != said, first
        assert _wait_lm(feature, 0)["names"] > 0  # the home's names are in it
        cfr = 'BRINGING(theme:"the banana",beneficiary:"to granny annie")'
        body = {"text": said, "cfr": cfr, "source": "voice", "heard": first["heard"]}
        label = client.post("/api/annotations/commands", json=body, headers=AUTH).json()
        assert label["heard"] == first["heard"]
        _wait_lm(feature, 1)  # remade in the background, before anything is said
        again = _push_to_talk(client, said)
        assert again["heard"] == said, again
        assert any("recogniser rebuilt" in e.text for e in runtime.events.since(0)[1])
        assert client.delete(f"/api/annotations/commands/{label['id']}", headers=AUTH).status_code == 204
        _wait_lm(feature, 0)
        assert _push_to_talk(client, said)["heard"] == first["heard"]  # the same LM as before
    finally:
        feature.executor.cancel()
        feature.close()
        runtime.stop()


def test_the_labelled_sentences_and_a_revision_that_follows_every_change(tmp_path: Path) -> None:
    path = tmp_path / "annotations.sqlite"
    with AnnotationStore(path) as store:
        assert store.revision() == (0, 0) and store.sentences() == []
        store.add("go to the kitchen", parse_cfr('MOTION(goal:"to the kitchen")'))
        store.add("bring me the mug", parse_cfr('BRINGING(beneficiary:"me",theme:"the mug")'))
        store.add("go to the kitchen", parse_cfr('MOTION(goal:"to the kitchen")'))  # said again
        assert store.sentences() == ["go to the kitchen", "bring me the mug"]  # each once, newest first
        assert store.sentences(limit=1) == ["go to the kitchen"]
        before = store.revision()
        with AnnotationStore(path) as other:  # `hri nlu annotations` writing the same file
            other.add("where is the mug", parse_cfr('BEING_LOCATED(theme:"the mug")'))
        assert store.revision() != before and store.revision() == (4, 4)
        assert store.delete(2) and store.revision() == (3, 4)
        assert store.sentences() == ["where is the mug", "go to the kitchen"]


def test_a_name_the_map_learns_is_expected_after_a_remake_in_the_background(
    tmp_path: Path, shared_parser, monkeypatch
) -> None:
    said = "bring me the harmonica"
    runtime, feature = _console(tmp_path, shared_parser)
    runtime.start()
    try:
        client = TestClient(create_api(runtime, token=TOKEN))
        assert _push_to_talk(client, said)["heard"] != said  # no harmonica in this home
        names = feature.status()["asr_lm"]["names"]
        known = feature.world.entities
        harmonica = Entity("harmonica_1", "Harmonica", ("harmonica",), (1.0, 1.0, 0.8))
        monkeypatch.setattr(feature.world, "entities", lambda: [*known(), harmonica])
        _push_to_talk(client, said)  # decoded as before: it does not wait for the remake it starts
        deadline = time.monotonic() + 30
        while feature.status()["asr_lm"]["names"] != names + 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert feature.status()["asr_lm"]["names"] == names + 1
        assert _push_to_talk(client, said)["heard"] == said
    finally:
        feature.executor.cancel()
        feature.close()
        runtime.stop()
