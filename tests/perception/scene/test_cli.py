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
    assert model.is_file() and "dlc(" in r.output  # DLC by default: the best by CV in the benchmark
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


def test_sweep_writes_plots_selection_and_combinations(tmp_path: Path, tiny_sim: Path) -> None:
    out = tmp_path / "study"
    r = runner.invoke(app, ["scene", "sweep", "--data", str(tiny_sim), "--out", str(out), "--test-sequences", "seq02",
                            "--descriptor", "rgb-orb-D10-L0-xy", "--descriptor", "rgb-dsift-D10-L1-x",
                            "--descriptor", "depth-dsift-D10-L1-xy", "--classifier", "svm", "--classifier", "knn"])  # fmt: skip
    assert r.exit_code == 0, r.output
    result = json.loads((out / "results.json").read_text())
    assert len(result["rows"]) == 6 and {row["classifier"] for row in result["rows"]} == {"svm", "knn"}
    assert result["n_test"] == 8 and result["n_train"] == 16
    sizes = {row["descriptor"]: row["size"] for row in result["rows"]}
    assert sizes == {"rgb-orb-D10-L0-xy": 10, "rgb-dsift-D10-L1-x": 30, "depth-dsift-D10-L1-xy": 50}
    kinds = {(c["pair"], c["combination"]) for c in result["combinations"]}
    assert kinds == {(p, k) for p in ("same-source", "different-source") for k in ("dlc", "clc")}
    for s in result["selection"]:
        assert s["interval"][0] <= s["size"] < s["interval"][1]
    for name in (
        "accuracy_vs_size_rgb.png",
        "accuracy_vs_size_depth.png",
        "confusion_best_single.png",
        "report.md",
    ):
        assert (out / name).stat().st_size > 500


def test_plain_progress_for_a_log_file() -> None:
    from console.commands.scene import _plain_progress

    lines: list[str] = []
    update = _plain_progress(lines.append, every_s=3600)
    for i in range(1, 11):
        update("features", i, 10)
    assert len(lines) == 2  # the first call and the last, nothing in between
    assert "features: 10/10" in lines[-1] and "min left" in lines[-1]


def test_sweep_benchmark_protocol_and_cache(tmp_path: Path, tiny_sim: Path) -> None:
    out, cache = tmp_path / "study", tmp_path / "cache"
    args = ["scene", "sweep", "--data", str(tiny_sim), "--out", str(out), "--test-sequences", "seq02",
            "--train-stride", "2", "--descriptor", "rgb-dsift-D10-L0-xy", "--descriptor", "depth-dsift-D10-L0-xy",
            "--classifier", "svm", "--cache", str(cache)]  # fmt: skip
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    result = json.loads((out / "results.json").read_text())
    assert (result["n_train"], result["n_test"]) == (8, 8)
    assert (cache / "results" / "rows.jsonl").is_file()
    r = runner.invoke(app, [a for a in args if a != "--test-sequences" and a != "seq02"])
    assert r.exit_code == 2 and "--test-sequences" in r.output
