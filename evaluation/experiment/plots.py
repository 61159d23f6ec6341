"""The experiment's PNGs: Table 2 as heat maps of ratio x percentile (success and precision),
Table 1 as lines over the percentile, Table 3 as bars with intervals, success against time per
system, and per-tree bars (the paper's Figures 23-28)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

DPI = 80
SYSTEM_COLOURS = {"basic": "#8c8c8c", "rm": "#1f77b4", "irm": "#d62728"}


def write_plots(out: Path, tables: dict) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, draw in (("table1.png", _table1), ("table2.png", _table2),
                       ("table3.png", _table3), ("success_time.png", _success_time),
                       ("per_tree.png", _per_tree)):
        figure = draw(tables)
        if figure is not None:
            path = out / name
            figure.savefig(path, dpi=DPI, bbox_inches="tight")
            plt.close(figure)
            written.append(path)
    return written


def _errors(rows, metric, scale=1.0):
    means = np.array([_value(r[f"{metric}_mean"]) for r in rows]) * scale
    low = np.array([_value(r[f"{metric}_low"], r[f"{metric}_mean"]) for r in rows]) * scale
    high = np.array([_value(r[f"{metric}_high"], r[f"{metric}_mean"]) for r in rows]) * scale
    return means, np.vstack([means - low, high - means])


def _value(value, fallback=None):
    if value is None:
        value = fallback
    return np.nan if value is None else float(value)


def _table1(tables):
    rows = tables["table1"]
    if not rows:
        return None
    figure, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    basic = next((r for r in rows if r["configuration"] == "basic"), None)
    for ax, metric, title in zip(axes, ("success_rate", "precision"),
                                 ("success rate", "precision"), strict=True):
        for name in ("RI", "MI"):
            family = [r for r in rows if r["configuration"] == name]
            if family:
                means, errors = _errors(family, metric, 100)
                ax.errorbar([r["percentile"] for r in family], means, yerr=errors, capsize=3,
                            marker="o", label=f"{name} alone")
        if basic is not None and basic[f"{metric}_mean"] is not None:
            ax.axhline(100 * basic[f"{metric}_mean"], color="k", ls="--", label="basic")
        ax.set(xlabel="percentile threshold", ylabel=f"{title} (%)", title=f"Table 1: {title}")
        ax.legend()
    return figure


def _table2(tables):
    rows = tables["table2"]
    if not rows:
        return None
    ratios = list(dict.fromkeys(r["configuration"] for r in rows))
    percentiles = sorted({r["percentile"] for r in rows})
    figure, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, metric, title in zip(axes, ("success_rate", "precision"),
                                 ("success rate (%)", "precision (%)"), strict=True):
        grid = np.full((len(ratios), len(percentiles)), np.nan)
        for r in rows:
            grid[ratios.index(r["configuration"]), percentiles.index(r["percentile"])] = \
                100 * _value(r[f"{metric}_mean"])
        image = ax.imshow(grid, cmap="viridis", aspect="auto")
        for (i, j), value in np.ndenumerate(grid):
            ax.text(j, i, "-" if np.isnan(value) else f"{value:.1f}", ha="center",
                    va="center", color="w" if value < np.nanmean(grid) else "k", fontsize=8)
        ax.set_xticks(range(len(percentiles)), [f"{p:g}" for p in percentiles])
        ax.set_yticks(range(len(ratios)), ratios)
        ax.set(xlabel="percentile threshold", ylabel="HI:RI:MI", title=f"Table 2: {title}")
        figure.colorbar(image, ax=ax)
    return figure


def _table3(tables):
    rows = tables["table3"]
    if not rows:
        return None
    figure, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, metric, title, scale in ((axes[0], "success_rate", "success rate (%)", 100),
                                     (axes[1], "robot_seconds", "robot time (s)", 1)):
        for k, sides in enumerate(("lane", "both")):
            group = [r for r in rows if r["sides"] == sides]
            means, errors = _errors(group, metric, scale)
            x = np.arange(len(group)) + 4 * k
            ax.bar(x, means, yerr=errors, capsize=4,
                   color=[SYSTEM_COLOURS[r["system"]] for r in group])
            for xi, r in zip(x, group, strict=True):
                ax.text(xi, 0, f"{r['system']}\n{sides}", ha="center", va="bottom", fontsize=7,
                        color="w")
        ax.set(title=f"Table 3: {title} and its 95 % interval", xticks=[])
    return figure


def _success_time(tables):
    worlds = tables["table3_worlds"]
    if not worlds:
        return None
    figure, ax = plt.subplots(figsize=(6, 4))
    for system, colour in SYSTEM_COLOURS.items():
        for sides, marker in (("lane", "o"), ("both", "s")):
            points = [(w["robot_seconds"], 100 * w["success_rate"]) for w in worlds
                      if w["system"] == system and w["sides"] == sides
                      and w["robot_seconds"] is not None]
            if points:
                xs, ys = zip(*points, strict=True)
                ax.scatter(xs, ys, c=colour, marker=marker, label=f"{system} {sides}")
    ax.set(xlabel="robot time (s)", ylabel="success rate (%)",
           title="each world: success against time")
    ax.legend(fontsize=7)
    return figure


def _per_tree(tables):
    rows = [r for r in tables["per_tree"] if r["sides"] == "lane"]
    if not rows:
        return None
    trees = sorted({r["tree"] for r in rows})
    figure, ax = plt.subplots(figsize=(9, 3.6))
    width = 0.27
    for k, system in enumerate(("basic", "rm", "irm")):
        group = sorted((r for r in rows if r["system"] == system), key=lambda r: r["tree"])
        if not group:
            continue
        means, errors = _errors(group, "harvested")
        x = np.array([trees.index(r["tree"]) for r in group]) + (k - 1) * width
        ax.bar(x, means, width, yerr=errors, capsize=3, color=SYSTEM_COLOURS[system],
               label=system)
    fruits = [next(r["fruits_mean"] for r in rows if r["tree"] == t) for t in trees]
    ax.plot(range(len(trees)), fruits, "k_", markersize=20, label="fruits")
    ax.set_xticks(range(len(trees)), trees)
    ax.set(ylabel="fruits harvested", title="per tree, one lane (mean and 95 % interval)")
    ax.legend()
    return figure
