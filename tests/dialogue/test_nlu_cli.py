"""`hri nlu parse|train|eval` through typer's runner and one real subprocess."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from typer.testing import CliRunner

from console.cli import app
from tests.support import ROOT

GOLDEN = Path(__file__).parent / "golden"
runner = CliRunner()


def test_parse_cfr_and_json() -> None:
    r = runner.invoke(app, ["nlu", "parse", "go to the kitchen and bring me a glass of water"])
    assert r.exit_code == 0, r.output
    assert (
        r.stdout.strip()
        == 'MOTION(goal:"to the kitchen")#BRINGING(beneficiary:"me",theme:"a glass of water")'
    )
    r = runner.invoke(app, ["nlu", "parse", "follow the doctor", "--json"])
    assert r.exit_code == 0
    assert json.loads(r.stdout)["frames"] == [{"frame": "Cotheme", "elements": {"Cotheme": "the doctor"}}]


def test_parse_nothing_understood() -> None:
    r = runner.invoke(app, ["nlu", "parse", "%%%% ####"])
    assert r.exit_code == 1 and "no command understood" in r.output
    r = runner.invoke(app, ["nlu", "parse", "", "--json"])
    out = json.loads(r.stdout)
    assert r.exit_code == 0 and out["frames"] == [] and out["reason"].startswith("no command understood")


def test_eval_jsonl_with_shipped_model() -> None:
    r = runner.invoke(app, ["nlu", "eval", "--corpus", str(GOLDEN / "commands.jsonl"), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert {"acc", "agc_f1", "agc_head_f1", "exact", "n", "per_frame"} <= set(out)
    assert out["n"] == 17 and out["acc"] >= 0.9
    r = runner.invoke(app, ["nlu", "eval", "--corpus", str(GOLDEN / "commands.jsonl"), "--baseline"])
    assert r.exit_code == 0 and "AcC" in r.stdout and "frame" in r.stdout


def test_train_and_eval_folds(tmp_path: Path) -> None:
    from tests.dialogue.conftest import HURIC_EN

    out = tmp_path / "model"
    r = runner.invoke(app, ["nlu", "train", "--corpus", str(HURIC_EN / "Simpleset"), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "stage 2" in r.stdout and (out / "predicates.crfsuite").is_file()
    r = runner.invoke(app, ["nlu", "parse", "grab the bottle", "--model", str(out)])
    assert r.exit_code == 0 and r.stdout.startswith("TAKING(")
    r = runner.invoke(
        app,
        ["nlu", "eval", "--corpus", str(HURIC_EN / "Simpleset"), "--folds", "2", "--json", "--no-supplement"],
    )
    assert r.exit_code == 0, r.output
    res = json.loads(r.stdout)
    assert res["n"] == 41 and set(res["groups"]) == {"fold1", "fold2"}


def test_train_like_a_model_takes_its_settings(tmp_path: Path) -> None:
    """`--like`: the retrained parser decodes as the model it replaces (the shipped one's options
    were chosen by --tune-decoding), not with the defaults."""
    from dialogue.nlu.parser import DEFAULT_MODEL_DIR
    from tests.dialogue.conftest import HURIC_EN

    shipped = json.loads((DEFAULT_MODEL_DIR / "model.json").read_text())
    assert shipped["decoding"]  # else this test shows nothing
    out = tmp_path / "model"
    args = ["nlu", "train", "--corpus", str(HURIC_EN / "Simpleset"), "--out", str(out), "--no-supplement"]
    r = runner.invoke(app, [*args, "--like", str(DEFAULT_MODEL_DIR)])
    assert r.exit_code == 0, r.output
    meta = json.loads((out / "model.json").read_text())
    assert meta["decoding"] == shipped["decoding"] and meta["config"] == shipped["config"]
    r = runner.invoke(app, [*args, "--like", str(tmp_path / "nowhere")])
    assert r.exit_code == 2 and "not a frame-parser model directory" in r.output
    r = runner.invoke(app, [*args, "--like", str(DEFAULT_MODEL_DIR), "--tune-decoding"])
    assert r.exit_code == 2 and "either take the settings" in r.output


def test_help_texts() -> None:
    r = runner.invoke(app, ["nlu", "--help"])
    assert r.exit_code == 0 and "parse" in r.stdout and "eval" in r.stdout and "train" in r.stdout
    r = runner.invoke(app, ["nlu", "eval", "--help"])
    assert "--by-subcorpus" in r.stdout and "--folds" in r.stdout


def test_subprocess_json() -> None:
    cmd = [
        sys.executable,
        "-c",
        "from console.cli import main; main()",
        "nlu",
        "parse",
        "open the fridge",
        "--json",
    ]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60, check=True)
    assert json.loads(out.stdout)["frames"] == [
        {"frame": "Closure", "elements": {"Containing_object": "the fridge"}}
    ]


def test_dialogue_is_standalone() -> None:
    code = (
        "import sys, dialogue.nlu, dialogue.grounding, dialogue.nlu.evaluate, dialogue.nlu.baseline;"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('perception', 'console', 'robot_io')];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=60)


def test_bad_model_path_is_a_usage_error(tmp_path: Path) -> None:
    r = runner.invoke(app, ["nlu", "parse", "go home", "--model", str(tmp_path / "none")])
    assert r.exit_code == 2 and "not a frame-parser model directory" in r.output
