"""Which runs the tables need, and the keys that name them."""

from __future__ import annotations

import pytest

from evaluation.experiment.plan import RunSpec, plan_runs, spread_checks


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
    assert len(checks) == 6 * 3 and {r.seed for r in checks} == {1, 2, 3}
    assert all(r.system == "rm" and r.sides == "lane" for r in checks)
    assert "--decision" in checks[0].demo_args()


def test_all_three_tables_plan_each_run_once() -> None:
    runs = plan_runs({1, 2, 3}, list(range(1, 7)))
    assert len(runs) == len(set(runs)) == 6 * 6 + 2 + 6 * 3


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


def test_a_spec_is_a_pass_only_as_basic_in_the_lane_without_weights() -> None:
    assert RunSpec(1, "basic", "lane").is_pass
    assert not RunSpec(1, "basic", "both").is_pass
    assert not RunSpec(1, "rm", "lane").is_pass
    assert not RunSpec(1, "basic", "lane", weights=(0, 1, 0), percentile=50.0).is_pass
    assert RunSpec(1, "basic", "lane", replicate=2).is_pass  # a noise run is a pass too


def test_a_specs_role() -> None:
    assert RunSpec(1, "rm", "lane", weights=(0, 1, 0), percentile=50.0).role == "check"
    assert RunSpec(1, "basic", "lane", replicate=1).role == "noise"
    assert RunSpec(1, "irm", "both").role == "table3"


def test_a_specs_name_and_key_spelled_out() -> None:
    spec = RunSpec(3, "rm", "lane", weights=(5.0, 3.0, 2.5), percentile=40.0, replicate=2,
                   trees=("tree1", "tree2"))
    assert spec.name() == "s3-rm-lane-w5_3_2.5-p40-r2-ttree1_tree2"
    assert RunSpec(1, "basic", "both").name() == "s1-basic-both"
    code = "abc123abc123+1a2b3c4d" + "9" * 19
    assert RunSpec(1, "basic", "both").key(code) == "s1-basic-both-abc123abc123-1a2b3c4d"


def test_the_demo_arguments_spelled_out() -> None:
    assert RunSpec(1, "irm", "both").demo_args() == ["--system", "irm", "--sides", "both"]
    spec = RunSpec(2, "rm", "lane", weights=(5.0, 3.0, 2.5), percentile=37.5,
                   trees=("tree1", "tree3"))
    assert spec.demo_args() == ["--system", "rm", "--sides", "lane", "--weights", "5:3:2.5",
                                "--percentile", "37.5", "--decision", "map",
                                "--trees", "tree1,tree3"]


def test_a_spec_as_a_dict_and_back_from_json_lists() -> None:
    spec = RunSpec(2, "rm", "lane", weights=(0.0, 1.0, 0.0), percentile=50.0, trees=("t1",))
    assert spec.as_dict() == {"seed": 2, "system": "rm", "sides": "lane",
                              "weights": (0.0, 1.0, 0.0), "percentile": 50.0, "replicate": 0,
                              "trees": ("t1",), "role": "check"}
    back = RunSpec.from_dict({"seed": 2, "system": "rm", "sides": "lane", "weights": [0, 1, 0],
                              "percentile": 50.0, "trees": ["t1"], "role": "check",
                              "other": 1})
    assert back == spec and isinstance(back.weights, tuple) and isinstance(back.trees, tuple)
    assert RunSpec.from_dict({"seed": 4, "system": "basic", "sides": "lane",
                              "replicate": 2}) == RunSpec(4, "basic", "lane", replicate=2)


def test_tables_1_and_2_planned_in_order() -> None:
    check = ((1.0, 2.0, 3.0), 30.0)
    runs = plan_runs({2}, [7, 8, 9, 10], trees=("t",), checks=(check,))
    assert runs == [
        *(RunSpec(s, "basic", "lane", trees=("t",)) for s in (7, 8, 9, 10)),
        RunSpec(7, "basic", "lane", replicate=1, trees=("t",)),
        RunSpec(7, "basic", "lane", replicate=2, trees=("t",)),
        *(RunSpec(s, "rm", "lane", weights=(1.0, 2.0, 3.0), percentile=30.0, trees=("t",))
          for s in (7, 8, 9))]
    assert plan_runs({1}, [7, 8, 9, 10], trees=("t",), checks=(check,)) == runs


def test_table3_planned_in_order() -> None:
    runs = plan_runs({3}, [1, 2], trees=("t",))
    others = [("basic", "both"), ("rm", "lane"), ("rm", "both"), ("irm", "lane"),
              ("irm", "both")]
    assert runs == [
        RunSpec(1, "basic", "lane", trees=("t",)), RunSpec(2, "basic", "lane", trees=("t",)),
        *(RunSpec(s, system, sides, trees=("t",)) for s in (1, 2) for system, sides in others),
        RunSpec(1, "basic", "lane", replicate=1, trees=("t",)),
        RunSpec(1, "basic", "lane", replicate=2, trees=("t",))]


def test_inside_a_checkout_the_version_is_the_commit_and_a_digest_of_the_edit(tmp_path) -> None:
    import hashlib
    import subprocess

    from evaluation.experiment.plan import code_version

    def git(*args: str) -> str:
        return subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args],
                              cwd=tmp_path, check=True, capture_output=True, text=True).stdout

    git("init", "-q")
    (tmp_path / "a.py").write_text("x = 1\n")
    git("add", "a.py")
    git("commit", "-q", "-m", "one")
    head = git("rev-parse", "HEAD").strip()
    (tmp_path / "untracked.py").write_text("y = 1\n")
    assert code_version(tmp_path) == head
    (tmp_path / "a.py").write_text("x = 2\n")
    diff = git("diff", "HEAD")
    assert code_version(tmp_path) == f"{head[:12]}+{hashlib.sha256(diff.encode()).hexdigest()[:8]}"
    git("add", "a.py")  # staged, the same edit: the same version
    assert code_version(tmp_path) == f"{head[:12]}+{hashlib.sha256(diff.encode()).hexdigest()[:8]}"


def test_outside_a_checkout_the_digest_is_of_the_packages_python_files_in_order(tmp_path) -> None:
    import hashlib

    from evaluation.experiment.plan import code_version

    for package, name, text in (("services", "a.py", "s = 1\n"), ("cli", "b.py", "c = 1\n"),
                                ("services/sub", "c.py", "d = 1\n"),
                                ("services", "notes.txt", "no\n"), ("other", "o.py", "o\n")):
        (tmp_path / package).mkdir(parents=True, exist_ok=True)
        (tmp_path / package / name).write_text(text)
    # services before cli (the packages' order), each package's files sorted by path
    expected = hashlib.sha256(b"s = 1\n" + b"d = 1\n" + b"c = 1\n").hexdigest()
    assert code_version(tmp_path) == "nogit" + expected


def test_by_default_the_version_is_of_the_checkout_holding_the_package(monkeypatch) -> None:
    from evaluation.experiment import plan

    roots = []

    def git(root, *args):
        roots.append(root)
        return "f" * 40 + "\n" if args[0] == "rev-parse" else ""

    monkeypatch.setattr(plan, "_git", git)
    assert plan.code_version() == "f" * 40
    assert all((root / "evaluation" / "experiment" / "plan.py").samefile(plan.__file__)
               for root in roots) and len(roots) == 2


def test_the_default_checks_are_six_configurations_spread_over_the_families_and_percentiles(
        ) -> None:
    checks = {(r.weights, r.percentile) for r in plan_runs({1, 2}, [1, 2, 3])
              if r.role == "check"}
    # the diagonal of (RI, MI, 5:3:2, 6:3:1, 4:3:3, 3:5:2) x (20 .. 60), written out by hand
    assert checks == {((0.0, 1.0, 0.0), 20.0), ((0.0, 0.0, 1.0), 30.0), ((5, 3, 2), 40.0),
                      ((6, 3, 1), 50.0), ((4, 3, 3), 60.0), ((3, 5, 2), 20.0)}


@pytest.mark.parametrize(("families", "percentiles", "expected"), [
    ([(5, 3, 2)], [40.0], [((5, 3, 2), 40.0)]),  # a one-cell grid: all of it
    ([(5, 3, 2), (6, 3, 1)], [60.0, 20.0], [((5, 3, 2), 20.0), ((6, 3, 1), 60.0),
                                            ((5, 3, 2), 60.0), ((6, 3, 1), 20.0)]),
    ([(1, 0, 0)], [20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0],
     [((1, 0, 0), p) for p in (20.0, 30.0, 40.0, 50.0, 60.0, 70.0)]),
], ids=["one cell", "four cells: all", "one family: six percentiles"])
def test_with_fewer_than_six_configurations_all_are_checked_and_never_one_twice(
        families, percentiles, expected) -> None:
    checks = spread_checks(families, percentiles)
    assert list(checks) == expected and len(set(checks)) == len(checks)


def test_a_plan_of_table_2_alone_checks_its_own_ratios_and_percentiles() -> None:
    runs = plan_runs({2}, [1], percentiles=(40.0,), ratios=((5, 3, 2), (6, 3, 1)))
    assert {(r.weights, r.percentile) for r in runs if r.role == "check"} == {
        ((5, 3, 2), 40.0), ((6, 3, 1), 40.0)}
