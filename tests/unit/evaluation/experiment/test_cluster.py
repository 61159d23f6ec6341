"""Runs as Ray tasks, against a stand-in `ray` module that records what it was asked (no
cluster): how the runner starts or joins one, submits, cancels on a stop and shuts down, and
where a task writes its run."""

from __future__ import annotations

import sys
import tempfile
import threading
from pathlib import Path

import pytest

from evaluation.experiment import cluster
from evaluation.experiment.cluster import ClusterUnavailable, RayRunner, ray_runner
from evaluation.experiment.plan import RunSpec

CODE = "a" * 40
SPEC = RunSpec(2, "rm", "lane")


class _Ref:
    def __init__(self, args) -> None:
        self.args = args

    def future(self) -> str:
        return f"future of {self.args[0]['seed']}"


class _Ray:
    def __init__(self, fail: Exception | None = None) -> None:
        self.inits, self.remotes, self.cancelled, self.shutdowns = [], [], [], 0
        self.fail = fail

    def init(self, **kwargs) -> None:
        self.inits.append(kwargs)
        if self.fail is not None:
            raise self.fail

    def remote(self, **options):
        ray = self

        def wrap(function):
            ray.remotes.append((options, function))

            class Task:
                @staticmethod
                def remote(*args):
                    return _Ref(args)

            return Task

        return wrap

    def cancel(self, ref) -> None:
        self.cancelled.append(ref)

    def shutdown(self) -> None:
        self.shutdowns += 1


@pytest.fixture
def ray(monkeypatch) -> _Ray:
    fake = _Ray()
    monkeypatch.setitem(sys.modules, "ray", fake)
    return fake


def test_without_ray_the_cluster_is_unavailable_with_the_hint(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ClusterUnavailable, match=r"pip install -e '\.\[cluster\]'"):
        RayRunner("local", CODE, threading.Event(), Path("w"), False)


def test_local_starts_a_cluster_here_and_shuts_it_down(ray, tmp_path) -> None:
    runner = RayRunner("local", CODE, threading.Event(), tmp_path, True, num_cpus=3)
    assert ray.inits == [{"num_cpus": 3, "include_dashboard": False, "log_to_driver": False}]
    assert ray.remotes == [({"num_cpus": 1, "max_retries": 0}, cluster._run_on_node)]
    assert runner._watch.daemon  # a watch that never wakes does not keep the driver alive
    runner.close()
    assert ray.shutdowns == 1 and ray.cancelled == []


def test_an_address_joins_that_cluster_and_leaves_it_running(ray, tmp_path) -> None:
    runner = RayRunner("10.0.0.1:6379", CODE, threading.Event(), tmp_path, False)
    assert ray.inits == [{"address": "10.0.0.1:6379", "log_to_driver": False}]
    runner.close()
    assert ray.shutdowns == 0


@pytest.mark.parametrize("error", [ConnectionError("refused"), RuntimeError("refused"),
                                   ValueError("refused")])
def test_a_cluster_that_cannot_be_reached_is_unavailable(monkeypatch, tmp_path, error) -> None:
    monkeypatch.setitem(sys.modules, "ray", _Ray(fail=error))
    with pytest.raises(ClusterUnavailable,
                       match=r"^cannot reach the Ray cluster at h:1: refused$"):
        RayRunner("h:1", CODE, threading.Event(), tmp_path, False)


def test_a_submitted_run_is_a_task_of_its_spec_and_the_runs_arguments(ray, tmp_path) -> None:
    runner = RayRunner("local", CODE, threading.Event(), tmp_path, True)
    assert runner.submit(SPEC) == "future of 2"
    (ref,) = runner._refs
    assert ref.args == (SPEC.as_dict(), CODE, str(tmp_path), True)


def test_a_stop_cancels_every_task(ray, tmp_path) -> None:
    stop = threading.Event()
    runner = ray_runner("local", num_cpus=2)(CODE, stop, tmp_path, False)
    assert ray.inits[0]["num_cpus"] == 2
    runner.submit(SPEC)
    runner.submit(RunSpec(3, "rm", "lane"))
    stop.set()
    runner._watch.join(10)
    assert [r.args[0]["seed"] for r in ray.cancelled] == [2, 3]
    runner.close()  # cancels again: a task submitted after the watch woke
    assert [r.args[0]["seed"] for r in ray.cancelled] == [2, 3, 2, 3]
    assert ray.shutdowns == 1


def test_the_factory_passes_the_runs_arguments(ray, tmp_path) -> None:
    runner = ray_runner("h:1")(CODE, threading.Event(), tmp_path, True)
    assert ray.inits == [{"address": "h:1", "log_to_driver": False}]
    runner.submit(SPEC)
    assert runner._refs[0].args[1:] == (CODE, str(tmp_path), True)


def test_a_task_writes_under_the_work_directory_it_can(monkeypatch, tmp_path) -> None:
    calls = []
    monkeypatch.setattr(cluster, "run_spec", lambda *args: calls.append(args) or {"ok": 1})
    work = tmp_path / "new" / "work"
    assert cluster._run_on_node(SPEC.as_dict(), CODE, str(work), True) == {"ok": 1}
    assert calls == [(SPEC, CODE, work, None, True)] and work.is_dir()


def test_a_task_that_cannot_write_there_uses_its_temporary_directory(monkeypatch,
                                                                     tmp_path) -> None:
    calls = []
    monkeypatch.setattr(cluster, "run_spec", lambda *args: calls.append(args))
    (tmp_path / "file").write_text("not a directory")
    cluster._run_on_node(SPEC.as_dict(), CODE, str(tmp_path / "file" / "work"), False)
    assert calls == [(SPEC, CODE, Path(tempfile.gettempdir()) / "orchard-experiment", None,
                      False)]


def test_a_work_directory_without_write_access_is_not_used(monkeypatch, tmp_path) -> None:
    calls = []
    monkeypatch.setattr(cluster, "run_spec", lambda *args: calls.append(args))
    monkeypatch.setattr(cluster.os, "access", lambda path, mode: mode != cluster.os.W_OK)
    cluster._run_on_node(SPEC.as_dict(), CODE, str(tmp_path), False)
    assert calls[0][2] == Path(tempfile.gettempdir()) / "orchard-experiment"


def test_a_task_writes_under_a_work_directory_there_already(monkeypatch, tmp_path) -> None:
    calls = []
    monkeypatch.setattr(cluster, "run_spec", lambda *args: calls.append(args))
    cluster._run_on_node(SPEC.as_dict(), CODE, str(tmp_path), False)
    assert calls == [(SPEC, CODE, tmp_path, None, False)]
