"""What the operator sees while a mission runs, and the report at the end (rich)."""

from __future__ import annotations

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from schemas.mission import MissionFeedback, MissionResult


class TourDisplay:
    """A progress bar over the stops, with the current tree, phase and distance to go."""

    def __init__(self, console: Console) -> None:
        self._progress = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.fields[info]}"),
            TimeElapsedColumn(), console=console, transient=False)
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
    table = Table(title="Tour")
    for column in ("stop", "tree", "reached", "position error (m)", "yaw error (deg)", "sim s"):
        table.add_column(column, justify="right")
    for i, stop in enumerate(result.stops, 1):
        table.add_row(str(i), stop.tree_id, "yes" if stop.reached else f"[red]no[/] {stop.reason}",
                      f"{stop.position_error_m:.3f}", f"{stop.yaw_error_deg:.2f}",
                      f"{stop.sim_seconds:.1f}")
    table.caption = f"{result.sim_seconds:.1f} s simulated in {result.wall_seconds:.1f} s wall"
    return table
