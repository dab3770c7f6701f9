"""The experiments report: Markdown tables and PNG figures in the spirit of the paper's Figs.
10-18."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from amgen import atomic

# The RMSE of the position error the paper measured in its experiments (section 7), off / on.
PAPER_RMSE = {
    "paper-trajectory": {"off": 0.636, "on": 0.205},
    "paper-path": {"off": 0.4817, "on": 0.175},
}


def _load(out: Path, run: dict):
    path = out / run["log"] / "log.csv"
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return {name: data[:, i] for i, name in enumerate(header)}


def _find(runs, **keys):
    return next(r for r in runs if all(r[k] == v for k, v in keys.items()))


def _columns(log, prefix, count):
    return np.column_stack([log[f"{prefix}{i}"] for i in range(count)])


def figures(out: Path, runs) -> list[tuple[str, str]]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    made = []

    def save(fig, name, caption):
        fig.tight_layout()
        atomic.save_figure(fig, out / name, dpi=110)
        plt.close(fig)
        made.append((name, caption))

    position = sorted({r["scenario"] for r in runs if r["scenario"].startswith("paper-position")})
    if position:
        fig = plt.figure(figsize=(7, 6))
        ax = fig.add_subplot(projection="3d")
        for name in position:
            log = _load(
                out, _find(runs, scenario=name, backend="c", setting="realistic", compensation="on")
            )
            ax.plot(log["xi0"], log["xi1"], log["xi2"], label=name)
        ax.scatter(
            [log["xi_d0"][0]],
            [log["xi_d1"][0]],
            [log["xi_d2"][0]],
            color="k",
            marker="*",
            s=120,
            label="xi_d",
        )
        (
            ax.set_xlabel("x [m]"),
            ax.set_ylabel("y [m]"),
            ax.set_zlabel("z [m]"),
            ax.legend(fontsize=7),
        )
        save(
            fig,
            "fig10_position_paths.png",
            "End-effector paths from the four initial conditions of Table 4 "
            "(realistic setting, compensation on, the pose as the controller read it; cf. Figs. "
            "10-11a).",
        )
        last = position[-1]
        log = _load(
            out, _find(runs, scenario=last, backend="c", setting="realistic", compensation="on")
        )
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        for i, label in enumerate(["x", "y", "z"]):
            a1.plot(log["t"], log[f"xi_d{i}"] - log[f"xi{i}"], label=f"e_{label} [m]")
        a1.plot(log["t"], np.angle(np.exp(1j * (log["xi_d3"] - log["xi3"]))), label="e_o [rad]")
        a1.set_ylabel("task errors"), a1.legend(fontsize=7), a1.grid(alpha=0.3)
        for i in range(4, len([k for k in log if k.startswith("q") and k[1:].isdigit()])):
            a2.plot(log["t"], log[f"q{i}"], label=f"q{i - 3}")
        (
            a2.set_xlabel("t [s]"),
            a2.set_ylabel("joint angles [rad]"),
            a2.legend(fontsize=7),
            a2.grid(alpha=0.3),
        )
        save(
            fig,
            "fig11_12_position_errors_joints.png",
            f"{last}: control errors and arm joints converging to q_d "
            "through the null space (cf. Figs. 11b, 12).",
        )
    for name, fig_id in (("paper-trajectory", "fig13_14"), ("paper-path", "fig16_17")):
        if not any(r["scenario"] == name for r in runs):
            continue
        compensations = ["off", "on"] + (["switch:75"] if name == "paper-trajectory" else [])
        fig = plt.figure(figsize=(12, 5))
        ax = fig.add_subplot(1, 2, 1, projection="3d")
        ref = _load(
            out, _find(runs, scenario=name, backend="c", setting="realistic", compensation="on")
        )
        ax.plot(ref["xi_d0"], ref["xi_d1"], ref["xi_d2"], "k--", lw=1, label="reference")
        for c in compensations:
            log = _load(
                out, _find(runs, scenario=name, backend="c", setting="realistic", compensation=c)
            )
            ax.plot(log["xi0"], log["xi1"], log["xi2"], lw=1, label=f"compensation {c}")
        (
            ax.set_xlabel("x [m]"),
            ax.set_ylabel("y [m]"),
            ax.set_zlabel("z [m]"),
            ax.legend(fontsize=7),
        )
        a2 = fig.add_subplot(1, 2, 2)
        for c in compensations:
            log = _load(
                out, _find(runs, scenario=name, backend="c", setting="realistic", compensation=c)
            )
            rho = np.sqrt(sum((log[f"xi_d{i}"] - log[f"xi{i}"]) ** 2 for i in range(3)))
            a2.plot(log["t"], rho, lw=1, label=f"compensation {c}")
        (
            a2.set_xlabel("t [s]"),
            a2.set_ylabel("position error norm [m]"),
            a2.set_yscale("log"),
            a2.legend(fontsize=7),
        )
        a2.grid(alpha=0.3)
        save(
            fig,
            f"{fig_id}_{name}.png",
            f"{name}, realistic setting: end-effector against the reference and the "
            "position error norm (cf. Figs. 13-14, 16-17).",
        )
        fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharey=False)
        for c in ("off", "on"):
            log = _load(
                out, _find(runs, scenario=name, backend="c", setting="realistic", compensation=c)
            )
            n = len([k for k in log if k.startswith("mu_K")])
            error = _columns(log, "mu_K", n) - _columns(log, "mu", n)
            axes[0].plot(
                log["t"], np.linalg.norm(error[:, :4], axis=1), lw=1, label=f"compensation {c}"
            )
            axes[1].plot(
                log["t"], np.linalg.norm(error[:, 4:], axis=1), lw=1, label=f"compensation {c}"
            )
        axes[0].set_title("platform |mu_K - mu|"), axes[1].set_title("arm |mu_K - mu|")
        for a in axes:
            a.set_xlabel("t [s]"), a.legend(fontsize=7), a.grid(alpha=0.3)
        save(
            fig,
            f"fig15_18_{name}_velocity_errors.png",
            f"{name}: velocity errors with and without dynamic compensation (cf. Figs. 15, 18).",
        )
    return made


def write_report(out: Path, results: dict) -> None:
    runs = results["runs"]
    lines = [
        "# amgen experiments: the paper's section 7",
        "",
        "Generated by `amgen experiments`. Every run is in "
        "`runs/<scenario>-<setting>-<compensation>-<backend>/` "
        "(log.csv, summary.json). Errors are those of the plant's true end-effector pose.",
        "",
        "## RMSE of the position error, with and without dynamic compensation (C backend)",
        "",
        "Whole run, and in parentheses its second half (after the approach from the initial "
        "condition, "
        "which dominates the position runs).",
        "",
        "| scenario | setting | off [m] | on [m] | switch at 75 s [m] | paper: off / on "
        "(measured) |",
        "|---|---|---|---|---|---|",
    ]
    for scenario in sorted({r["scenario"] for r in runs}):
        for setting in ("ideal", "realistic"):
            cells = {}
            for r in runs:
                if r["scenario"] == scenario and r["setting"] == setting and r["backend"] == "c":
                    cells[r["compensation"]] = (
                        f"{r['rmse_position']:.4f} ({r['rmse_position_second_half']:.4f})"
                    )
            paper = PAPER_RMSE.get(scenario)
            measured = f"{paper['off']} / {paper['on']}" if paper else ""
            lines.append(
                f"| {scenario} | {setting} | {cells.get('off', '')} | {cells.get('on', '')} | "
                f"{cells.get('switch:75', '')} | {measured} |"
            )
    for r in runs:
        if "rmse_position_after_switch" in r and r["backend"] == "c":
            paper = PAPER_RMSE.get(r["scenario"], {})
            lines += [
                "",
                f"{r['scenario']}, {r['setting']}, compensation switched on at 75 s as in the "
                f"paper: RMSE "
                f"{r['rmse_position_before_switch']:.4f} m before (kinematic control only), "
                f"{r['rmse_position_after_switch']:.4f} m after (paper, measured: "
                f"{paper.get('off')} / "
                f"{paper.get('on')} m).",
            ]
    agreement = results["backend_agreement"]
    lines += [
        "",
        f"C and Python logs agree to {agreement['ideal']:.2e} (ideal) and "
        f"{agreement['realistic']:.2e} "
        "(realistic): the largest absolute difference over every column of every pair of logs.",
        "",
        "## All runs",
        "",
        "| scenario | backend | setting | compensation | RMSE position [m] | RMSE orientation "
        "[rad] | "
        "final position error [m] | max final joint error [rad] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        lines.append(
            f"| {r['scenario']} | {r['backend']} | {r['setting']} | {r['compensation']} | "
            f"{r['rmse_position']:.4f} | {r['rmse_orientation']:.4f} | "
            f"{r['final_position_error']:.2e} | "
            f"{r['max_final_joint_error']:.2e} |"
        )
    lines += ["", "## Figures", ""]
    for name, caption in figures(out, runs):
        lines += [f"![{caption}]({name})", "", f"*{caption}*", ""]
    atomic.write_text(out / "report.md", "\n".join(lines) + "\n")
