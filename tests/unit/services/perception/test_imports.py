"""What perception's modules import: the world file only where the canopy record reads the
surveyed trees (and refuses a world with fruits), never the simulator (the service beside the
simulator: tests/integration/services/perception/test_node.py)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from services.perception.canopy import surveyed_trees
from services.sim.worldgen import generate_world

PERCEPTION = Path(__file__).resolve().parents[4] / "services" / "perception"


def test_only_the_canopy_record_reads_a_world_file() -> None:
    """Fruit positions live only in the world file: of perception's modules only the canopy
    record's imports it, for the surveyed trees."""
    for path in PERCEPTION.rglob("*.py"):
        tree = ast.parse(path.read_text())
        imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                    for alias in node.names}
        imported |= {node.module or "" for node in ast.walk(tree)
                     if isinstance(node, ast.ImportFrom)}
        assert "services.sim" not in imported, path
        if path.name != "canopy.py":
            assert "schemas.world" not in imported, path


def test_the_canopy_record_refuses_a_world_with_fruits(tmp_path) -> None:
    world = generate_world(3)
    full, surveyed = tmp_path / "full.json", tmp_path / "surveyed.json"
    full.write_text(world.model_dump_json())
    surveyed.write_text(world.model_copy(update={"fruits": []}).model_dump_json())
    with pytest.raises(ValueError, match="surveyed world"):
        surveyed_trees(str(full))
    assert [t.id for t in surveyed_trees(str(surveyed))] == [t.id for t in world.trees]
