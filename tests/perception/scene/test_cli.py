"""`hri scene dataset / train / eval` end to end through the CLI (typer's runner, in process)."""

import json
from pathlib import Path

from typer.testing import CliRunner

from console.cli import app

runner = CliRunner()


def test_train_and_eval_json(tmp_path: Path, tiny_sim: Path) -> None:
    model = tmp_path / "m.npz"
    r = runner.invoke(app, ["scene", "train", "--data", str(tiny_sim), "--out", str(model),
                            "--descriptor", "rgb-orb-D10-L1-xy", "--descriptor", "depth-dsift-D10-L0-xy"])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert model.is_file() and "clc(" in r.output
    r = runner.invoke(app, ["scene", "eval", "--model", str(model), "--data", str(tiny_sim), "--json"])
    assert r.exit_code == 0, r.output
    report = json.loads(r.stdout.strip().splitlines()[-1])
    assert {"accuracy", "per_class", "confusion", "n"} <= set(report)
    assert report["n"] == 24 and 0.0 <= report["accuracy"] <= 1.0


def test_bad_input_exits_with_a_message(tmp_path: Path, tiny_sim: Path) -> None:
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"junk")
    r = runner.invoke(app, ["scene", "eval", "--model", str(junk), "--data", str(tiny_sim)])
    assert r.exit_code == 2 and "junk.npz: not a scene model" in r.output
    r = runner.invoke(
        app, ["scene", "train", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "m.npz")]
    )
    assert r.exit_code == 2 and "nope: no such dataset" in r.output
    r = runner.invoke(app, ["scene", "train", "--data", str(tiny_sim), "--out", str(tmp_path / "m.npz"),
                            "--descriptor", "rgb-bogus"])  # fmt: skip
    assert r.exit_code == 2 and "rgb-bogus" in r.output
    r = runner.invoke(app, ["scene", "dataset", "--out", str(tmp_path / "d")])
    assert r.exit_code == 2 and "--sim" in r.output


def test_dataset_command_writes_a_sim_dataset(tmp_path: Path) -> None:
    out = tmp_path / "d"
    r = runner.invoke(
        app, ["scene", "dataset", "--sim", "--out", str(out), "--frames", "3", "--size", "64x48"]
    )
    assert r.exit_code == 0, r.output
    lines = (out / "labels.csv").read_text().splitlines()
    assert lines[0].startswith("frame,label,sequence,depth") and len(lines) == 4
    r = runner.invoke(app, ["scene", "dataset", "--sim", "--out", str(out), "--frames", "3"])
    assert r.exit_code == 2 and "already there" in r.output
