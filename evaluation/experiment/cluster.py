"""Runs as tasks on a Ray cluster (`--ray ADDRESS`, `local` to start one here): each task runs
`orchard demo` on its node, which starts its own fleet there. Ray is an optional extra
(`pip install -e '.[cluster]'`): nothing else imports it.

Every node needs this package installed as the driver has it (the same path on a shared file
system, or the same checkout); a task writes its run's files under the work directory if the
node can, else under the node's temporary directory, and returns the record to the driver.
"""

from __future__ import annotations

import os
import tempfile
import threading
from concurrent.futures import Future
from pathlib import Path

from evaluation.experiment.execute import run_spec
from evaluation.experiment.plan import RunSpec
from evaluation.experiment.sweep import RunnerFactory

INSTALL_HINT = "Ray is an optional extra: pip install -e '.[cluster]'"


class ClusterUnavailable(RuntimeError):
    """Ray is not installed, or the cluster cannot be reached."""


def _ray():
    try:
        import ray
    except ImportError as exc:
        raise ClusterUnavailable(INSTALL_HINT) from exc
    return ray


def _run_on_node(spec: dict, code: str, work_root: str, keep: bool) -> dict:
    root = Path(work_root)
    try:
        root.mkdir(parents=True, exist_ok=True)
        writable = os.access(root, os.W_OK)
    except OSError:
        writable = False
    if not writable:
        root = Path(tempfile.gettempdir()) / "orchard-experiment"
    return run_spec(RunSpec.from_dict(spec), code, root, None, keep)


class RayRunner:
    """One Ray task a run, one CPU each; a stop cancels them (the task's demo is told to stop
    and stops its fleet; a task Ray kills takes its demo with it)."""

    def __init__(self, address: str, code: str, stop: threading.Event, work_root: Path,
                 keep: bool, num_cpus: int | None = None) -> None:
        ray = _ray()
        self._ray, self._args, self._stop = ray, (code, str(work_root), keep), stop
        self._started_here = address == "local"
        try:
            if self._started_here:
                ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=address, log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise ClusterUnavailable(f"cannot reach the Ray cluster at {address}: {exc}"
                                     ) from exc
        self._task = ray.remote(num_cpus=1, max_retries=0)(_run_on_node)
        self._refs: list = []
        self._watch = threading.Thread(target=self._cancel_on_stop, daemon=True)
        self._watch.start()

    def submit(self, spec: RunSpec) -> Future:
        ref = self._task.remote(spec.as_dict(), *self._args)
        self._refs.append(ref)
        return ref.future()

    def _cancel_on_stop(self) -> None:
        self._stop.wait()
        for ref in list(self._refs):
            self._ray.cancel(ref)  # KeyboardInterrupt in the task: its demo stops its fleet

    def close(self) -> None:
        if self._stop.is_set():
            self._cancel_on_stop()
        if self._started_here:
            self._ray.shutdown()


def ray_runner(address: str, num_cpus: int | None = None) -> RunnerFactory:
    return lambda code, stop, work_root, keep: RayRunner(address, code, stop, work_root, keep,
                                                         num_cpus)
