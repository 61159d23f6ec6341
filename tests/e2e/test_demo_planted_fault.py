"""A planted fault in the whole fleet: the harvest's collision scene without the trees'
branches (a `sitecustomize` on the services' path replaces the scene's obstacles; nothing in
the code under test knows of it). The mission then sweeps the arm through branches, and the
judge, reading only the simulator's contacts, counts them: the collisions a report shows are
measured, not assumed. Tree2 of the default orchard from its lane: the one-tree run where the
fault shows (18 collision events measured; tree1's five picks happen to miss its branches)."""

from __future__ import annotations

import pytest

from tests.e2e.conftest import last_json, orchard

pytestmark = pytest.mark.e2e

PLANT = '''\
import services.harvest.pick.scene as scene

_whole = scene.world_obstacles


def _without_branches(trees, obstacles, base, reach_m=scene.REACH_M):
    return [o for o in _whole(trees, obstacles, base, reach_m) if "/branch_" not in o.name]


scene.world_obstacles = _without_branches
'''


def test_a_scene_without_branches_makes_the_mission_hit_them(tmp_path, default_world) -> None:
    plant = tmp_path / "plant"
    plant.mkdir()
    (plant / "sitecustomize.py").write_text(PLANT)
    run = orchard("demo", "--system", "irm", "--sides", "lane", "--trees", "tree2",
                  "--world", str(default_world), "--json", cwd=tmp_path, timeout=420,
                  env={"PYTHONPATH": str(plant)})
    assert run.returncode == 0, run.stderr[-3000:]
    report = last_json(run.stdout)
    wood = [c for c in report["contacts"] if c["kind"] == "wood"]
    assert report["collisions"] >= 1 and wood, report["contacts"]
    # what the fault removed is what was hit: branches, never the trunk the scene still holds
    assert all("/branch_" in c["body"] for c in wood), wood
