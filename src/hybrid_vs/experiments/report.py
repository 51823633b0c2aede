"""Our figures beside the paper's (config/paper.yaml): the table the runners print, and the
plots they write (matplotlib, PNG, no display).

    python -m hybrid_vs.experiments.report DIR [DIR ...] --out FIGURE.png

draws the bar chart of several results folders (say, hybrid and kinect_only) beside the paper.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from hybrid_vs.config import load_config

METRICS = (("success_rate", "success rate", 100.0, "%"), ("median_time_to_goal_s", "time to goal", 1.0, "s"),
           ("median_iterations", "iterations", 1.0, ""), ("median_error_mm", "error", 1.0, "mm"))
MODE_COLOURS = {"EtoH": "#9ecae1", "EinH": "#a1d99b"}


def paper_figures(scenario: str, mode: str) -> dict:
    """The paper's figures for a scenario and mode ({} where it gives none)."""
    return dict(load_config("paper").get(scenario, {}).get(mode, {}))


def _fmt(value: Optional[float], scale: float, unit: str) -> str:
    if value is None:
        return "-"
    text = f"{value * scale:.0f}" if unit == "%" else f"{value * scale:.1f}"
    return f"{text} {unit}".strip()


def figures_table(summary: Mapping) -> str:
    """A text table: each metric, ours and the paper's."""
    paper = paper_figures(summary["scenario"], summary["mode"])
    lines = [f"{summary['scenario']} ({summary['mode']}, {summary['runner']} runner, {summary['trials']} trials, "
             f"seed {summary['seed']}; {summary['sim_time_s']:.0f} s sim in {summary['wall_time_s']:.0f} s wall)",
             f"{'':16s} {'ours':>10s} {'paper':>10s}"]
    for key, label, scale, unit in METRICS:
        if summary.get(key) is None and key not in paper:
            continue
        lines.append(f"{label:16s} {_fmt(summary.get(key), scale, unit):>10s} {_fmt(paper.get(key), scale, unit):>10s}")
    return "\n".join(lines)


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_distances(histories: Sequence[Sequence[tuple]], out: Path, tolerance_m: float) -> None:
    """Per trial, the scored distance (mm, truth) over time, with the mode shaded."""
    plt = _pyplot()
    n = len(histories)
    cols = min(4, max(1, n))
    rows = int(np.ceil(n / cols)) if n else 1
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.2 * rows), squeeze=False, sharey=True)
    for k, ax in enumerate(axes.flat):
        if k >= n or not histories[k]:
            ax.axis("off")
            continue
        t = np.array([h[0] for h in histories[k]])
        t -= t[0]
        err = 1000.0 * np.array([h[1] for h in histories[k]])
        modes = [h[2] for h in histories[k]]
        start = 0
        for i in range(1, len(modes) + 1):
            if i == len(modes) or modes[i] != modes[start]:
                ax.axvspan(t[start], t[min(i, len(t) - 1)], color=MODE_COLOURS.get(modes[start], "#eeeeee"), lw=0)
                start = i
        ax.plot(t, err, "k", lw=0.8)
        ax.axhline(1000.0 * tolerance_m, color="r", lw=0.6, ls="--")
        ax.set_yscale("log")
        ax.set_title(f"trial {k}", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0][0].set_ylabel("distance to goal (mm)", fontsize=8)
    fig.suptitle("distance to the goal (truth); blue EtoH, green EinH; red: tolerance", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def plot_paths(waypoints: np.ndarray, histories: Sequence[Sequence[tuple]], out: Path) -> None:
    """A 3D view of the waypoints, the tip's path and the selected estimates."""
    plt = _pyplot()
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    waypoints = np.asarray(waypoints, dtype=float)
    ax.scatter(*waypoints.T, c="r", s=30, label="waypoints")
    tips = np.array([h[3] for hist in histories for h in hist])
    estimates = np.array([h[4] for hist in histories for h in hist if h[4] is not None])
    if len(tips):
        ax.plot(*tips[::5].T, "k", lw=0.6, label="tip")
    if len(estimates):
        ax.scatter(*estimates[::25].T, c="b", s=2, alpha=0.4, label="estimates")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def plot_bars(summaries: Sequence[Mapping], out: Path) -> None:
    """Per metric, each summary's figure beside the paper's for its scenario and mode."""
    plt = _pyplot()
    keys = [m for m in METRICS if any(s.get(m[0]) is not None for s in summaries)]
    fig, axes = plt.subplots(1, max(1, len(keys)), figsize=(3.2 * max(1, len(keys)), 3.0), squeeze=False)
    for ax, (key, label, scale, unit) in zip(axes[0], keys):
        names, ours, paper = [], [], []
        for s in summaries:
            names.append(s["mode"])
            ours.append((s.get(key) or 0.0) * scale)
            paper.append((paper_figures(s["scenario"], s["mode"]).get(key) or 0.0) * scale)
        x = np.arange(len(names))
        ax.bar(x - 0.2, ours, 0.4, label="ours")
        ax.bar(x + 0.2, paper, 0.4, label="paper")
        ax.set_xticks(x, names, fontsize=8)
        ax.set_title(f"{label} ({unit})" if unit else label, fontsize=9)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(", ".join(sorted({s["scenario"] for s in summaries})), fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hybrid_vs.experiments.report", description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+", help="results folders holding summary.json")
    parser.add_argument("--out", required=True, help="PNG to write")
    args = parser.parse_args(argv)
    summaries = []
    for d in args.dirs:
        path = Path(d) / "summary.json"
        if not path.is_file():
            parser.error(f"{path}: no summary.json")
        summaries.append(json.loads(path.read_text(encoding="utf-8")))
    plot_bars(summaries, Path(args.out))
    for s in summaries:
        print(figures_table(s))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
