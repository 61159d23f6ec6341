"""Only the simulator gets the orchard's fruits: the planners get the surveyed world."""

from __future__ import annotations

from cli.lifecycle import Launch, supervisor_for
from schemas.world import load_world
from services.sim.worldgen import generate_world


def test_the_planners_world_has_everything_but_the_fruits(tmp_path) -> None:
    world = tmp_path / "w.json"
    world.write_text(generate_world(3).model_dump_json())
    launch = Launch(fleet_file=None, endpoint=None, robot=None, world=world, record=None,
                    default_seed=3, run_dir=tmp_path / "run")
    supervisor, _ = supervisor_for(launch)
    configs = {child.name: child.config for child in supervisor._children}
    assert load_world(configs["sim"]["world"]).fruits == generate_world(3).fruits
    readers = [name for name, config in configs.items() if "world" in config]
    assert sorted(readers) == ["control", "harvest", "localise", "navigation", "perception",
                              "sim"]
    for name in ("navigation", "harvest", "control", "perception"):
        surveyed = load_world(configs[name]["world"])
        assert surveyed.fruits == []
        assert surveyed.model_copy(update={"fruits": generate_world(3).fruits}) == \
            generate_world(3)
