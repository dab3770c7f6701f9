"""Arm configurations of maximal manipulability w = sqrt(det(J J^T)) (Remark 5, ref. [35]).

For users who do not know good desired joint angles q_d for the secondary task (eq. 90). w does
not depend on the platform pose (a yaw rotates the task rows of J by an orthogonal matrix, which
leaves det(J J^T) unchanged), so the search runs over the arm joints only: multi-start L-BFGS-B
(scipy) within joint bounds, seeded.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from amgen.control.scenario import bundled_scenarios, load_scenario
from amgen.model.description import RobotDescription
from amgen.runtime import loader


def manipulability(
    desc: RobotDescription, q_arm, values: dict | None = None, module=None, pp=None
) -> float:
    module = module or loader.python_module(desc)
    pp = pp or module.prepare(values)
    J = module.task_jacobian(np.concatenate([np.zeros(4), q_arm]), pp)
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


def best_configurations(
    desc: RobotDescription,
    values: dict | None = None,
    bounds=None,
    starts: int = 20,
    seed: int = 0,
    keep: int = 3,
):
    """The ``keep`` best distinct local maxima: [(q_arm, w), ...], best first."""
    module = loader.python_module(desc)
    pp = module.prepare(values)
    joints = desc.n - 4
    bounds = bounds or [(-np.pi, np.pi)] * joints
    rng = np.random.default_rng(seed)
    found = []
    for _ in range(starts):
        x0 = np.array([rng.uniform(lo, hi) for lo, hi in bounds])
        result = minimize(
            lambda x: -manipulability(desc, x, module=module, pp=pp),
            x0,
            method="L-BFGS-B",
            bounds=bounds,
        )
        q, w = result.x, -float(result.fun)
        if all(np.max(np.abs(q - other)) > 1e-3 for other, _ in found):
            found.append((q, w))
    return sorted(found, key=lambda item: -item[1])[:keep]


def report(desc: RobotDescription, starts: int = 20, seed: int = 0) -> list[str]:
    """The lines ``amgen manipulability`` prints: the best configurations, and w at the q_d of
    every bundled scenario of this robot, for comparison."""
    joints = [j.name for j in desc.joints]
    lines = [
        f"robot {desc.name}: arm configurations of maximal manipulability w = sqrt(det(J J^T))"
    ]
    for q, w in best_configurations(desc, starts=starts, seed=seed):
        lines.append(
            f"  w = {w:.5f}  at " + ", ".join(f"{n} = {v:+.4f}" for n, v in zip(joints, q))
        )
    for name, _ in bundled_scenarios():
        scenario = load_scenario(name)
        if scenario.robot == desc.name:
            w = manipulability(desc, np.array(scenario.q_d))
            lines.append(f"  (q_d of scenario {name}: w = {w:.5f})")
    return lines
