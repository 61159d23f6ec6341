"""The simulator's state on disk, so that a simulator killed and restarted by its supervisor puts
the robot back where it was and the mission goes on.

The file is small JSON (base and odometry poses, arm joints, every fruit's state, sim time),
written whole to a temporary file beside it and moved over it with os.replace, so a reader (or a
crash half-way through a write) never sees half a file. It is kept only for a restart after a
crash: a clean shutdown (SIGINT/SIGTERM, `orchard down`, the supervisor gone) deletes it, so the
next `orchard up` starts the robot fresh at the world's start pose. A file is restored only when it
was written for the same robot and the same world (name, seed and a digest of the whole world
file) by a simulator started by the same parent process (the supervisor that restarts it; a new
`orchard up` is a new parent), so even a file a crash left behind is not resumed by another fleet.
A lock file beside it keeps two simulators from sharing one state file: the second runs without
one.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import logging
import os
import tempfile
from pathlib import Path
from typing import Any, Final, Literal

from pydantic import Field, ValidationError

from schemas.base import Strict
from schemas.geometry import Pose2D
from schemas.world import World

log = logging.getLogger(__name__)

STATE_FORMAT: Final = "orchard-sim-state/1"
FruitStateName = Literal["on_tree", "in_gripper", "harvested", "dropped"]


class FruitState(Strict):
    id: str
    state: FruitStateName
    position: tuple[float, float, float]
    carrier: str | None = None
    offset: tuple[float, float, float] | None = None


class WorldId(Strict):
    name: str
    seed: int
    digest: str = Field(description="sha256 of the world as JSON")


class ParentId(Strict):
    pid: int
    started: int | None = Field(default=None,
                                description="The parent's start time (Linux clock ticks since "
                                            "boot), so a reused pid is not taken for it")


class SimState(Strict):
    format: Literal["orchard-sim-state/1"] = STATE_FORMAT
    robot: str
    world: WorldId
    parent: ParentId | None = None
    saved_at: float = Field(description="Wall time of the write (Unix seconds)")
    sim_time: float = Field(ge=0)
    base_pose: Pose2D
    odom_pose: Pose2D
    arm_positions: list[float] = Field(min_length=6, max_length=6)
    fruits: list[FruitState]
    rng: dict[str, Any] = Field(default_factory=dict,
                                description="numpy bit-generator states, by stream")


def world_id(world: World) -> WorldId:
    digest = hashlib.sha256(world.model_dump_json().encode()).hexdigest()
    return WorldId(name=world.name, seed=world.seed, digest=digest)


def parent_id(pid: int | None = None) -> ParentId:
    pid = os.getppid() if pid is None else pid
    return ParentId(pid=pid, started=_start_time(pid))


def _start_time(pid: int) -> int | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    try:  # the command name (field 2) may hold spaces and parentheses: split after its end
        return int(stat.rsplit(")", 1)[1].split()[19])
    except (IndexError, ValueError):
        return None


def mismatch(state: SimState, robot: str, world: WorldId, parent: ParentId | None) -> str | None:
    """Why `state` must not be restored here, or None when it may."""
    if state.robot != robot:
        return f"it is robot {state.robot!r}'s, not {robot!r}'s"
    if state.world.name != world.name or state.world.seed != world.seed:
        return (f"it is for world {state.world.name!r} (seed {state.world.seed}), not "
                f"{world.name!r} (seed {world.seed})")
    if state.world.digest != world.digest:
        return f"world {world.name!r} has changed since it was written"
    if parent is not None and state.parent != parent:
        return ("it was written by a simulator of another parent process (another fleet), not "
                "one this simulator's supervisor restarted")
    return None


class StateFile:
    """One simulator's state file: holds its lock from `open` to `close`."""

    def __init__(self, path: Path, lock: int) -> None:
        self.path = path
        self._lock: int | None = lock
        self._failed = False

    @classmethod
    def open(cls, path: str | Path) -> StateFile | None:
        """Take the file's lock; None (and a warning) when another simulator holds it or the
        folder cannot be made, so this one runs without a state file."""
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            lock = os.open(_lock_path(path), os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            log.warning("no state file: cannot use %s: %s", path, exc)
            return None
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(lock)
            log.warning("no state file: another simulator is using %s", path)
            return None
        return cls(path, lock)

    def load(self) -> tuple[SimState | None, str]:
        """The saved state, or None and why there is none."""
        try:
            text = self.path.read_bytes()
        except FileNotFoundError:
            return None, f"no state file at {self.path}"
        except OSError as exc:
            return None, f"cannot read {self.path}: {exc}"
        try:
            return SimState.model_validate_json(text), ""
        except ValidationError as exc:
            return None, f"{self.path} is not a simulator state ({exc.error_count()} problems)"

    def save(self, state: SimState) -> bool:
        """Write `state` atomically; a failure is logged (once until a write succeeds again) and
        the simulator carries on."""
        data = state.model_dump_json().encode()
        try:
            fd, temp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.name}.",
                                        suffix=".tmp")
            try:
                with os.fdopen(fd, "wb") as out:
                    out.write(data)
                os.replace(temp, self.path)
            except BaseException:
                with contextlib.suppress(OSError):
                    os.unlink(temp)
                raise
        except OSError as exc:
            if not self._failed:
                log.warning("cannot write the state file %s: %s", self.path, exc)
            self._failed = True
            return False
        self._failed = False
        return True

    def close(self, discard: bool) -> None:
        """Release the lock; with `discard` (a clean shutdown) delete the state file first."""
        if self._lock is None:
            return
        if discard:
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()
            with contextlib.suppress(FileNotFoundError):
                _lock_path(self.path).unlink()
        os.close(self._lock)
        self._lock = None


def _lock_path(path: Path) -> Path:
    return path.with_name(path.name + ".lock")
