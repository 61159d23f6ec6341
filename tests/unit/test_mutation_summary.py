"""`make mutate`'s per-module summary counts mutmut's statuses by the module each mutant is of."""

from __future__ import annotations

from tests.mutation_summary import table, tally

RESULTS = """\
    services.control.retry.x_orphaned__mutmut_1: killed
    services.control.retry.x_orphaned__mutmut_2: survived
    services.control.retry.x_met_a_restart__mutmut_1: timeout
    services.control.mission.xǁMissionǁarrive__mutmut_3: killed
    services.control.mission.xǁMissionǁarrive__mutmut_4: not checked
    deploy.tls.x_names__mutmut_7: no tests
    a line that names no mutant
"""


def test_each_mutant_counts_for_its_module_and_status() -> None:
    counts = tally(RESULTS.splitlines())
    assert set(counts) == {"services.control.retry", "services.control.mission", "deploy.tls"}
    assert dict(counts["services.control.retry"]) == {"killed": 1, "survived": 1, "timeout": 1}
    assert dict(counts["services.control.mission"]) == {"killed": 1, "not checked": 1}


def test_the_killed_share_is_of_the_mutants_run_a_timeout_counted_killed() -> None:
    rows = {row.split()[0]: row.split() for row in table(tally(RESULTS.splitlines()))[1:]}
    assert rows["services.control.retry"][-1] == "66.7"  # 2 of 3 run
    assert rows["services.control.mission"][-1] == "100.0"  # the one not checked is not run
    assert rows["deploy.tls"][-1] == "-"  # none run
