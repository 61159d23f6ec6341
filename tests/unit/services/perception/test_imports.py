"""What perception's modules import: nothing that loads the world file, where the fruit
positions live, nor the simulator (the service beside the simulator:
tests/integration/services/perception/test_node.py)."""

from __future__ import annotations

import ast
from pathlib import Path

PERCEPTION = Path(__file__).resolve().parents[4] / "services" / "perception"


def test_no_perception_module_reads_a_world_file() -> None:
    """Fruit positions live only in the world file: perception imports nothing that loads it."""
    for path in PERCEPTION.rglob("*.py"):
        tree = ast.parse(path.read_text())
        imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                    for alias in node.names}
        imported |= {node.module or "" for node in ast.walk(tree)
                     if isinstance(node, ast.ImportFrom)}
        assert not {"schemas.world", "services.sim"} & imported, path
