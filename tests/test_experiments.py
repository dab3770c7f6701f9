"""``amgen experiments`` and its report on a short scenario (issue #7): every run of the matrix,
the backend agreement, the report's tables and figures."""

import json

from amgen import resources
from amgen.control.experiments import run_experiments, run_matrix


def short_scenario(tmp_path):
    text = (resources.scenarios() / "paper-position-1.toml").read_text()
    text = text.replace('name = "paper-position-1"', 'name = "paper-position-short"')
    lines = [
        ("duration = 3.0" if line.startswith("duration") else line) for line in text.splitlines()
    ]
    path = tmp_path / "short.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_experiments_on_a_short_scenario(tmp_path):
    out = tmp_path / "out"
    results = run_experiments(out, [str(short_scenario(tmp_path))], workers=1)
    runs = results["runs"]
    # 2 settings x 2 compensations x 2 backends, every log and summary on disk
    assert len(runs) == 8 == len(run_matrix(["paper-position-short"]))
    assert {(r["setting"], r["compensation"], r["backend"]) for r in runs} == {
        (s, c, b) for s in ("ideal", "realistic") for c in ("off", "on") for b in ("python", "c")
    }
    for r in runs:
        assert (out / r["log"] / "log.csv").is_file() and r["scenario"] == "paper-position-short"
        assert len((out / r["log"] / "log.csv").read_text().splitlines()) == 1 + 31  # 3 s at 0.1 s
    # the two backends repeat each other's arithmetic: equal logs, ideal and realistic
    assert results["backend_agreement"] == {"ideal": 0.0, "realistic": 0.0}
    assert json.loads((out / "results.json").read_text()) == results
    report = (out / "report.md").read_text()
    assert report.count("| paper-position-short |") == 2 + 8  # the RMSE table, all runs
    assert "![" in report and (out / "fig10_position_paths.png").stat().st_size > 10_000
