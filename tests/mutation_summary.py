"""`make mutate`'s summary: per mutated module, the mutants killed, survived, timed out, with no
test that reaches them, and not run yet, and the share of those run that were killed (a timeout
counts as killed, as mutmut counts it).

    mutmut results --all true | python tests/mutation_summary.py
"""

from __future__ import annotations

import re
import sys
from collections import Counter, defaultdict

# mutmut 3 names a mutant `<module>.x_<function>__mutmut_<n>` (`xǁClassǁmethod` for a method)
NAME = re.compile(r"^\s*(?P<module>[\w.]+?)\.x[_ǁ].*__mutmut_\d+:\s*(?P<status>.+?)\s*$")
KILLED, RUN = {"killed", "timeout"}, {"killed", "timeout", "survived", "suspicious", "segfault"}
COLUMNS = ("killed", "survived", "timeout", "no tests", "not checked")


def tally(lines: list[str]) -> dict[str, Counter]:
    per_module: dict[str, Counter] = defaultdict(Counter)
    for line in lines:
        match = NAME.match(line)
        if match:
            per_module[match["module"]][match["status"]] += 1
    return dict(per_module)


def table(per_module: dict[str, Counter]) -> list[str]:
    rows = [f"{'module':48} " + " ".join(f"{c:>11}" for c in COLUMNS) + f" {'killed %':>9}"]
    for module, counts in sorted(per_module.items()):
        run = sum(counts[s] for s in RUN)
        share = f"{100 * sum(counts[s] for s in KILLED) / run:.1f}" if run else "-"
        rows.append(f"{module:48} " + " ".join(f"{counts[c]:>11}" for c in COLUMNS)
                    + f" {share:>9}")
    return rows


if __name__ == "__main__":
    print("\n".join(table(tally(sys.stdin.read().splitlines()))))
