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
