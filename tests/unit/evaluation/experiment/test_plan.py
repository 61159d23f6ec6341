"""Which runs the tables need, and the keys that name them."""

from __future__ import annotations

from evaluation.experiment.plan import CHECKS, RunSpec, plan_runs


def test_table3_is_every_system_both_ways_and_the_lane_basic_is_the_pass() -> None:
    runs = plan_runs({3}, [1, 2])
    table3 = [r for r in runs if r.role == "table3"]
    assert len(table3) == 2 * 3 * 2
    assert [r.seed for r in runs if r.is_pass and r.role == "table3"] == [1, 2]
    assert sum(r.role == "noise" for r in runs) == 2  # the first seed's pass, twice more


def test_tables_1_and_2_need_the_passes_the_checks_and_the_noise() -> None:
    runs = plan_runs({1, 2}, [1, 2, 3, 4])
    assert [r.seed for r in runs if r.role == "table3"] == [1, 2, 3, 4]  # the passes
    checks = [r for r in runs if r.role == "check"]
    assert len(checks) == len(CHECKS) * 3 and {r.seed for r in checks} == {1, 2, 3}
    assert all(r.system == "rm" and r.sides == "lane" for r in checks)
    assert "--decision" in checks[0].demo_args()


def test_all_three_tables_plan_each_run_once() -> None:
    runs = plan_runs({1, 2, 3}, list(range(1, 7)))
    assert len(runs) == len(set(runs)) == 6 * 6 + 2 + len(CHECKS) * 3


def test_keys_differ_by_spec_and_by_code_and_survive_a_round_trip() -> None:
    spec = RunSpec(3, "rm", "lane", weights=(5.0, 3.0, 2.0), percentile=40.0, trees=("tree1",))
    assert RunSpec.from_dict(spec.as_dict()) == spec
    assert spec.key("a" * 40) != spec.key("b" * 40)
    assert spec.key("abc123abc123+1a2b3c4d") != spec.key("abc123abc123")  # uncommitted edits
    assert len({RunSpec(1, "basic", "lane", replicate=r).key("c" * 40) for r in range(3)}) == 3


def test_outside_a_checkout_the_version_is_a_digest_of_the_packages_code(tmp_path) -> None:
    from evaluation.experiment.plan import code_version

    (tmp_path / "services").mkdir()
    (tmp_path / "services" / "a.py").write_text("x = 1\n")
    (tmp_path / ".venv").mkdir()
    (tmp_path / ".venv" / "b.py").write_text("not ours\n")
    first = code_version(tmp_path)
    (tmp_path / ".venv" / "b.py").write_text("still not ours\n")
    assert first.startswith("nogit") and code_version(tmp_path) == first
    (tmp_path / "services" / "a.py").write_text("x = 2\n")
    assert code_version(tmp_path) != first
