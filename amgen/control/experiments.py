"""``amgen experiments``: the paper's section 7 in both backends, ideal and realistic, with and
without dynamic compensation; writes results.json, report.md and PNG figures (Figs. 10-18)."""

from __future__ import annotations

import hashlib
import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from amgen import __version__, atomic, progress
from amgen.control.report import write_report
from amgen.control.scenario import bundled_scenarios, load_scenario, resolve_scenario
from amgen.control.simulate import run_scenario, write_outputs
from amgen.model.description import load_description, resolve_robot

SEED = 1  # the seed of the realistic disturbances (run_scenario's default)
SETTINGS_FILE = "settings.json"  # written last in a run directory: the run is complete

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


def run_directory(out, name, backend, setting, compensation) -> Path:
    label = f"{Path(name).stem}-{setting}-{compensation.replace(':', '')}-{backend}"
    return Path(out) / "runs" / label


def settings_hash(name, backend, setting, compensation) -> str:
    """SHA-256 of everything a run depends on: the scenario text, the robot description text, the
    parameter values, the amgen version, the backend, the setting, the compensation and the seed."""
    scenario_path = resolve_scenario(name)
    robot = load_scenario(scenario_path).robot
    desc = load_description(robot)
    settings = {
        "scenario": scenario_path.read_text(encoding="utf-8"),
        "robot": resolve_robot(robot).read_text(encoding="utf-8"),
        "parameters": desc.defaults(),
        "version": __version__,
        "backend": backend,
        "setting": setting,
        "compensation": compensation,
        "seed": SEED,
    }
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()


def _one(args):
    name, backend, setting, compensation, out, digest = args
    run = run_scenario(name, None, backend, compensation, SETTINGS[setting], SEED)
    directory = run_directory(out, name, backend, setting, compensation)
    write_outputs(run, directory)
    atomic.write_json(directory / SETTINGS_FILE, {"settings_hash": digest})  # last: complete
    return run.summary, str(directory)


def _finished(directory: Path, digest: str):
    """The summary of a complete run with the same settings hash, else None."""
    try:
        stored = json.loads((directory / SETTINGS_FILE).read_text())
        if stored.get("settings_hash") != digest or not (directory / "log.csv").is_file():
            return None
        return json.loads((directory / "summary.json").read_text())
    except (OSError, ValueError, AttributeError):
        return None


def run_experiments(out: Path, scenarios=None, workers: int = 2, resume: bool = False) -> dict:
    """``resume``: skip runs whose directory holds log.csv, summary.json and a settings.json
    with the same settings hash; redo the rest. The result is the same as a fresh run."""
    out.mkdir(parents=True, exist_ok=True)
    scenarios = scenarios or [name for name, _ in bundled_scenarios()]
    jobs = [job + (str(out), settings_hash(*job)) for job in run_matrix(scenarios)]
    done = [None] * len(jobs)
    if resume:
        for i, job in enumerate(jobs):
            directory = run_directory(out, *job[:4])
            summary = _finished(directory, job[5])
            done[i] = (summary, str(directory)) if summary is not None else None
    todo = [i for i, d in enumerate(done) if d is None]
    if todo:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = pool.map(_one, [jobs[i] for i in todo])
            for i, result in zip(todo, progress.track(results, len(todo), "experiments", "run")):
                done[i] = result
    runs = []
    for summary, directory in done:
        keys = (
            "scenario",
            "backend",
            "setting",
            "compensation",
            "rmse_position",
            "rmse_position_second_half",
            "rmse_orientation",
            "final_position_error",
            "final_orientation_error",
            "max_final_joint_error",
            "rmse_position_before_switch",
            "rmse_position_after_switch",
            "saturated_instants",
        )
        entry = {k: summary[k] for k in keys if k in summary}
        entry["log"] = os.path.relpath(directory, out)
        runs.append(entry)
    results = {"runs": runs, "backend_agreement": backend_agreement(out, runs)}
    atomic.write_json(out / "results.json", results)
    write_report(out, results)
    return results


def backend_agreement(out: Path, runs) -> dict:
    """max |C log - Python log| over every pair of runs that differ only in the backend."""
    worst = {"ideal": 0.0, "realistic": 0.0}
    logs = {}
    for r in runs:
        logs[(r["scenario"], r["setting"], r["compensation"], r["backend"])] = (
            out / r["log"] / "log.csv"
        )
    for (scenario, setting, compensation, backend), path in logs.items():
        if backend != "c":
            continue
        other = logs[(scenario, setting, compensation, "python")]
        a = np.loadtxt(path, delimiter=",", skiprows=1)
        b = np.loadtxt(other, delimiter=",", skiprows=1)
        worst[setting] = max(worst[setting], float(np.max(np.abs(a - b))))
    return worst
