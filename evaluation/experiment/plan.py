"""Which runs an experiment needs, and the key that names each run's file.

- Table 3: basic, rm and irm on every seed, in the lane alone (the paper's protocol) and from
  both lanes. basic in the lane alone is also the *exhaustive pass* Tables 1 and 2 are
  classified from: at each tree's nominal stop it attempts every perceived fruit inside the
  workspace boundary, nearest first, which is the pass the issue describes.
- The check: for six configurations of Tables 1 and 2 spread over their indices, ratios and
  percentiles (all of them where the plan has fewer), on the first three seeds, the real rm
  mission with the map's verdict alone, to put beside the estimate from the pass.
- The noise: the first seed's pass twice more.
"""

from __future__ import annotations

import hashlib
import subprocess
from dataclasses import asdict, dataclass
from pathlib import Path

from services.harvest.reach.criterion import Weights

TABLE1_INDICES: dict[str, Weights] = {"RI": (0.0, 1.0, 0.0), "MI": (0.0, 0.0, 1.0)}
TABLE2_RATIOS: tuple[Weights, ...] = ((5, 3, 2), (6, 3, 1), (4, 3, 3), (3, 5, 2))
PERCENTILES = (20.0, 30.0, 40.0, 50.0, 60.0)
CHECK_CONFIGURATIONS = 6
CHECK_SEEDS = 3
NOISE_REPLICATES = 3
SYSTEMS = ("basic", "rm", "irm")
SIDES = ("lane", "both")
# what a run's behaviour comes from, for the version outside a git checkout
CODE_PACKAGES = ("schemas", "fabric", "deploy", "description", "worldmap", "services", "cli",
                 "evaluation")


@dataclass(frozen=True)
class RunSpec:
    """One mission: a world seed and how the robot harvests it."""

    seed: int
    system: str
    sides: str
    weights: Weights | None = None  # a check's configuration (with the map's verdict alone)
    percentile: float | None = None
    replicate: int = 0  # the noise runs of a pass: 1, 2, ...
    trees: tuple[str, ...] | None = None  # a shorter mission (tests, quick looks)

    @property
    def role(self) -> str:
        if self.weights is not None:
            return "check"
        return "noise" if self.replicate else "table3"

    @property
    def is_pass(self) -> bool:
        """basic in the lane alone: the exhaustive pass Tables 1 and 2 classify."""
        return self.system == "basic" and self.sides == "lane" and self.weights is None

    def name(self) -> str:
        parts = [f"s{self.seed}", self.system, self.sides]
        if self.weights is not None:
            parts += ["w" + "_".join(f"{w:g}" for w in self.weights), f"p{self.percentile:g}"]
        if self.replicate:
            parts.append(f"r{self.replicate}")
        if self.trees:
            parts.append("t" + "_".join(self.trees))
        return "-".join(parts)

    def key(self, code: str) -> str:
        """The run's file stem: the spec and the code it ran on (a run of other code is
        another run)."""
        return f"{self.name()}-{code[:21].replace('+', '-')}"

    def demo_args(self) -> list[str]:
        """`orchard demo`'s arguments for this run (the world, run directory and recording are
        the runner's)."""
        args = ["--system", self.system, "--sides", self.sides]
        if self.weights is not None:
            args += ["--weights", ":".join(f"{w:g}" for w in self.weights),
                     "--percentile", f"{self.percentile:g}", "--decision", "map"]
        if self.trees:
            args += ["--trees", ",".join(self.trees)]
        return args

    def as_dict(self) -> dict:
        return {**asdict(self), "role": self.role}

    @classmethod
    def from_dict(cls, data: dict) -> RunSpec:
        fields = {k: data[k] for k in ("seed", "system", "sides", "weights", "percentile",
                                       "replicate", "trees") if k in data}
        for name in ("weights", "trees"):
            if fields.get(name) is not None:
                fields[name] = tuple(fields[name])
        return cls(**fields)


def spread_checks(families: list[Weights], percentiles, count: int = CHECK_CONFIGURATIONS
                  ) -> tuple[tuple[Weights, float], ...]:
    """`count` (weights, percentile) pairs of the grid, all where it has fewer: pair k is
    family k mod F at percentile (k mod F + k div F) mod P, a diagonal that gives each family a
    percentile of its own before any repeats, and walks the percentiles as it goes."""
    families, percentiles = list(families), sorted(percentiles)
    grid = len(families) * len(percentiles)
    return tuple((families[k % len(families)],
                  percentiles[(k % len(families) + k // len(families)) % len(percentiles)])
                 for k in range(min(count, grid)))


def check_families(tables: set[int], ratios=TABLE2_RATIOS) -> list[Weights]:
    """The weightings whose rows the plan's tables estimate: RI and MI (Table 1), the ratios
    (Table 2)."""
    return [*(TABLE1_INDICES.values() if 1 in tables else ()),
            *(tuple(ratios) if 2 in tables else ())]


def plan_runs(tables: set[int], seeds: list[int], trees: tuple[str, ...] | None = None,
              checks: tuple[tuple[Weights, float], ...] | None = None,
              percentiles=PERCENTILES, ratios=TABLE2_RATIOS) -> list[RunSpec]:
    """Every run the tables need, passes first (Tables 1 and 2 are ready soonest), each once;
    the checks `spread_checks` over the tables' grid unless given."""
    if checks is None:
        checks = spread_checks(check_families(tables, ratios), percentiles)
    runs: list[RunSpec] = [RunSpec(s, "basic", "lane", trees=trees) for s in seeds]
    if tables & {1, 2}:
        runs += [RunSpec(seeds[0], "basic", "lane", replicate=r, trees=trees)
                 for r in range(1, NOISE_REPLICATES)]
        runs += [RunSpec(s, "rm", "lane", weights=w, percentile=p, trees=trees)
                 for w, p in checks for s in seeds[:CHECK_SEEDS]]
    if 3 in tables:
        runs += [RunSpec(s, system, sides, trees=trees) for s in seeds for system in SYSTEMS
                 for sides in SIDES if (system, sides) != ("basic", "lane")]
        if not tables & {1, 2}:
            runs += [RunSpec(seeds[0], "basic", "lane", replicate=r, trees=trees)
                     for r in range(1, NOISE_REPLICATES)]
    return list(dict.fromkeys(runs))


def code_version(root: Path | None = None) -> str:
    """The code's git commit, with a digest of the uncommitted changes to tracked files where
    there are any (the same edit gives the same version); the package's own files' digest
    outside a checkout."""
    root = root or Path(__file__).resolve().parents[2]
    try:
        head = _git(root, "rev-parse", "HEAD").strip()
        diff = _git(root, "diff", "HEAD")
    except (OSError, subprocess.CalledProcessError):
        digest = hashlib.sha256()
        for package in CODE_PACKAGES:
            for path in sorted((root / package).rglob("*.py")):
                digest.update(path.read_bytes())
        return "nogit" + digest.hexdigest()
    if not diff:
        return head
    return f"{head[:12]}+{hashlib.sha256(diff.encode()).hexdigest()[:8]}"


def _git(root: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True,
                          check=True).stdout
