"""The Python API (issue #7): the README's example runs as printed, and the API gives what the
CLI gives."""

import math
import re

import numpy as np

import amgen
from amgen import resources


def readme_example() -> str:
    text = (resources.checkout() / "README.md").read_text(encoding="utf-8")
    section = text.split("## Python API", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_example_runs(tmp_path, monkeypatch, capsys):
    from amgen.identification.excitation import excite

    monkeypatch.chdir(tmp_path)
    excite(amgen.load_robot("paper"), tmp_path / "log.csv", duration=40.0)
    code = readme_example()
    assert len(code.strip().splitlines()) <= 12  # "a ten-line example"
    exec(compile(code, "README.md", "exec"), {})
    hover, final_error = (float(v) for v in capsys.readouterr().out.split())
    # g_z = Gp_z^-1 g0 (m_u + m1 + m2 + m3) with the defaults of robots/paper.toml
    assert math.isclose(hover, 9.81 * (9.5 + 0.35 + 0.30 + 0.15) / 1e4, rel_tol=1e-12)
    assert final_error < 0.01  # paper-position-1 ends within a centimetre (Table 4)
    assert (tmp_path / "my_generated" / "c" / "am_paper.c").is_file()


def test_load_model_takes_parameters_over_the_defaults():
    heavy = amgen.load_model("paper", "python", {"m3": 0.7})
    light = amgen.load_model("paper")
    q, mu = np.zeros(7), np.zeros(7)
    difference = heavy.evaluate(q, mu)["g"][2] - light.evaluate(q, mu)["g"][2]
    assert math.isclose(difference, 9.81 * 0.55 / 1e4, rel_tol=1e-9)  # 0.55 kg more, Gp_z = 1e4


def test_simulate_takes_the_options_of_the_command(tmp_path):
    """``amgen.simulate`` with ``amgen simulate``'s options gives the summary the command writes:
    single precision, and the prediction over the plant's input delay (a parameter file's
    ``[model] delay``). Each changes the run, so an option the API dropped would show."""
    import json

    from amgen.cli import main

    params = tmp_path / "delayed.toml"
    params.write_text("[parameters]\n\n[model]\ndelay = [0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05]\n")
    cases = [
        ({"precision": "float"}, ["--precision", "float"], {}),
        (
            {"params": params, "delay_compensation": "predict"},
            ["--params", str(params), "--delay-compensation", "predict"],
            {"params": params},  # the same delay, ignored by the controller
        ),
    ]
    for k, (options, flags, default) in enumerate(cases):
        run = amgen.simulate("paper-position-1", backend="c", **options)
        out = tmp_path / f"cli{k}"
        argv = ["simulate", "paper-position-1", "--backend", "c", "--out", str(out), *flags]
        assert main(argv) == 0
        written = json.loads((out / "summary.json").read_text())
        assert json.loads(json.dumps(run.summary)) == written, flags
        other = amgen.simulate("paper-position-1", backend="c", **default)
        assert other.summary["rmse_position"] != run.summary["rmse_position"], flags
    assert written["settings"]["delay_compensation"] == "predict"
