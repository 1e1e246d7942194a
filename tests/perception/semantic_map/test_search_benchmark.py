"""Smoke run of benchmarks/search.py on one case: the coffee mug carried to the kitchen counter,
searched for by the baseline and the executor's policy; it writes its report."""

import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[3] / "benchmarks" / "search.py"


def test_the_search_benchmark_finds_the_mug_and_writes_both_reports(tmp_path: Path) -> None:
    args = [sys.executable, str(BENCH), "--things", "coffee mug", "--surfaces", "kitchen counter,coffee mug",
            "--policies", "front only + places 1.5 m apart", "--out", str(tmp_path)]  # fmt: skip
    done = subprocess.run(args, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads((tmp_path / "report.json").read_text())
    base, front = report["policies"]
    assert (base["policy"], front["policy"]) == ("look around (baseline)", "front only + places 1.5 m apart")
    assert base["found"] == base["cases"] == 1 and base["ratio_to_baseline"] == 1.0
    assert front["executor"] and not base["executor"]  # the executor's policy is marked
    (run,) = report["runs"]["look around (baseline)"]
    assert run["found"] and 0 < run["seconds"] < 60 and run["thing"] == "coffee mug"
    assert report["skipped"] == [{"thing": "coffee mug", "onto": "coffee mug", "skipped": "no such surface"}]
    assert "| look around (baseline) | 1/1 |" in (tmp_path / "report.md").read_text()
