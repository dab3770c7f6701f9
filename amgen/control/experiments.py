"""``amgen experiments``: the paper's section 7 in both backends, ideal and realistic, with and
without dynamic compensation; writes results.json, report.md and PNG figures (Figs. 10-18)."""

from __future__ import annotations

import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from amgen.control.report import write_report
from amgen.control.scenario import bundled_scenarios
from amgen.control.simulate import run_scenario, write_outputs

SWITCH = {"paper-trajectory": "switch:75"}
SETTINGS = {"ideal": None, "realistic": "realistic"}


def run_matrix(scenarios):
    """(scenario, backend, setting, compensation) of every run."""
    runs = []
    for name in scenarios:
        for setting in SETTINGS:
            for compensation in ["off", "on"] + ([SWITCH[name]] if name in SWITCH else []):
                for backend in ("python", "c"):
                    runs.append((name, backend, setting, compensation))
    return runs


def _one(args):
    name, backend, setting, compensation, out = args
    run = run_scenario(name, None, backend, compensation, SETTINGS[setting])
    label = f"{run.scenario.name}-{setting}-{compensation.replace(':', '')}-{backend}"
    directory = Path(out) / "runs" / label
    write_outputs(run, directory)
    return run.summary, str(directory)


def run_experiments(out: Path, scenarios=None, workers: int = 2) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    scenarios = scenarios or [name for name, _ in bundled_scenarios()]
    jobs = [job + (str(out),) for job in run_matrix(scenarios)]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        done = list(pool.map(_one, jobs))
    runs = []
    for summary, directory in done:
        keys = ("scenario", "backend", "setting", "compensation", "rmse_position", "rmse_position_second_half",
                "rmse_orientation",
                "final_position_error", "final_orientation_error", "max_final_joint_error",
                "rmse_position_before_switch", "rmse_position_after_switch", "saturated_instants")
        entry = {k: summary[k] for k in keys if k in summary}
        entry["log"] = os.path.relpath(directory, out)
        runs.append(entry)
    results = {"runs": runs, "backend_agreement": backend_agreement(out, runs)}
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    write_report(out, results)
    return results


def backend_agreement(out: Path, runs) -> dict:
    """max |C log - Python log| over every pair of runs that differ only in the backend."""
    worst = {"ideal": 0.0, "realistic": 0.0}
    logs = {}
    for r in runs:
        logs[(r["scenario"], r["setting"], r["compensation"], r["backend"])] = out / r["log"] / "log.csv"
    for (scenario, setting, compensation, backend), path in logs.items():
        if backend != "c":
            continue
        other = logs[(scenario, setting, compensation, "python")]
        a = np.loadtxt(path, delimiter=",", skiprows=1)
        b = np.loadtxt(other, delimiter=",", skiprows=1)
        worst[setting] = max(worst[setting], float(np.max(np.abs(a - b))))
    return worst
