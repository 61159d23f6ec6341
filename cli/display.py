"""What the terminal shows: progress while a mission runs, tables, and the closing JSON line."""

from __future__ import annotations

import argparse
import json

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from schemas.mission import FleetStatus, MissionFeedback, MissionResult


class TourDisplay:
    """A progress bar over the stops, with the current tree, phase and distance to go."""

    # the elapsed time shows whole seconds: redrawn at rich's 10 Hz, the bar took a tenth of
    # a core of a machine the fleet shares (measured)
    REFRESH_HZ = 1.0

    def __init__(self, console: Console) -> None:
        self._progress = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.fields[info]}"),
            TimeElapsedColumn(), console=console, transient=False,
            refresh_per_second=self.REFRESH_HZ)
        self._task = self._progress.add_task("tour", total=None, info="starting")

    def __enter__(self) -> TourDisplay:
        self._progress.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._progress.stop()

    def update(self, feedback: MissionFeedback) -> None:
        distance = feedback.distance_remaining_m
        info = f"{feedback.tree_id}: {feedback.phase}"
        if distance is not None:
            info += f", {distance:5.2f} m to go"
        self._progress.update(self._task, total=feedback.stop_count,
                              completed=feedback.stop_index, info=info,
                              description=f"stop {feedback.stop_index + 1}/{feedback.stop_count}")


def report_table(result: MissionResult) -> Table:
    table = Table(title="Tour" if result.kind == "tour" else f"Harvest ({result.system})")
    for column in ("stop", "tree", "reached", "position error (m)", "yaw error (deg)", "sim s",
                   "picked / tried"):
        table.add_column(column, justify="right")
    for i, stop in enumerate(result.stops, 1):
        tried = [o for o in stop.outcomes if o.outcome != "skipped"]
        picked = sum(o.outcome == "harvested" for o in tried)
        where = " (station)" if stop.station else ""
        table.add_row(f"{i}{where}", stop.tree_id + (" far" if stop.side == "far" else ""),
                      "yes" if stop.reached else f"[red]no[/] {stop.reason}",
                      f"{stop.position_error_m:.3f}", f"{stop.yaw_error_deg:.2f}",
                      f"{stop.sim_seconds + stop.harvest_seconds:.1f}",
                      f"{picked}/{len(tried)}" if stop.outcomes else "-")
    table.caption = f"{result.sim_seconds:.1f} s simulated in {result.wall_seconds:.1f} s wall"
    return table


def paper_table(report: dict) -> Table:
    """Our run beside the paper's Table 3 (success rate and mission time)."""
    table = Table(title=f"{report['system']} against the paper's Table 3")
    for column in ("", "fruits", "harvested", "success rate", "error rate", "robot s",
                   "compute s"):
        table.add_column(column, justify="right")
    table.add_row("ours", str(report["fruits"]), str(report["harvested"]),
                  f"{report['success_rate']:.1%}", f"{report['error_rate']:.1%}",
                  f"{report['robot_seconds']:.1f}", f"{report['compute_seconds']:.1f}")
    paper = report.get("paper") or {}
    seconds = paper.get("sim_seconds")  # the paper's mission time: the robot's
    table.add_row("paper", "40-50", "-", f"{paper.get('success_rate', float('nan')):.1%}", "-",
                  f"{seconds:.2f}" if seconds else "-", "-")
    return table


def judged_table(report: dict) -> Table:
    """What the paper's Table 3 does not count (a table of its own: both fit 80 columns): the
    decision's precision, collisions (contact events with wood, posts and crates), fruits on
    the ground at the end, and contact events with foliage and with fruits; the localisation
    error over the mission beneath."""
    table = Table(title="and what it does not count")
    for column in ("precision", "collisions", "dropped", "foliage", "fruit contacts"):
        table.add_column(column, justify="right")
    precision = report.get("precision")
    table.add_row("-" if precision is None else f"{precision:.1%}",
                  *(_count(report.get(key))
                    for key in ("collisions", "dropped", "foliage_contacts", "fruit_contacts")))
    localisation = report.get("localisation")
    if localisation:
        table.caption = (f"localisation error: RMS {localisation['position_rms_m'] * 100:.1f} cm"
                         f" {localisation['yaw_rms_deg']:.2f}°, max "
                         f"{localisation['position_max_m'] * 100:.1f} cm "
                         f"{localisation['yaw_max_deg']:.2f}°")
    return table


def _count(value: int | None) -> str:
    return "-" if value is None else str(value)


def status_table(fleet: FleetStatus) -> Table:
    table = Table(title=f"fleet {fleet.robot}")
    for column in ("service", "state", "pid", "restarts"):
        table.add_column(column)
    for s in fleet.services:
        table.add_row(s.name, s.state, str(s.pid or "-"), str(s.restarts))
    if fleet.recordings:
        table.caption = "recording to " + ", then ".join(fleet.recordings)
    return table


def summary_table(summary: dict) -> Table:
    table = Table(title=f"{summary['path']}: {summary['message_count']} messages, "
                        f"{summary['duration_s']:.1f} s")
    for column in ("channel", "schema", "messages"):
        table.add_column(column)
    for channel in summary["channels"]:
        table.add_row(channel["topic"], channel["schema"], str(channel["count"]))
    return table


def visible_table(recall_by_visible: dict, threshold: float) -> Table:
    """The detector's recall by the share of each fruit's disc that shows."""
    table = Table(title=f"recall by visible share, at {threshold}")
    for column in ("visible", "fruits", "found", "recall"):
        table.add_column(column, justify="right")
    for bin_name, row in recall_by_visible.items():
        recall = "n/a" if row["recall"] is None else f"{row['recall']:.3f}"
        table.add_row(f"{bin_name} %", str(row["fruits"]), str(row["found"]), recall)
    return table


def emit(args: argparse.Namespace, console: Console, payload: dict, message: str | None) -> None:
    """With --json the payload is stdout's last line; otherwise the message, if any, on the
    console."""
    if args.json:
        print(json.dumps(payload))
    elif message:
        console.print(message)
