"""Speed of base planning (issue 4), against brute-force baselines measured in the same run.

  plan:      plan_bases for every fruit of generated worlds (about 50), maps and the world's
             footprint grids prepared beforehand (their costs printed: load s, world prep ms);
             median of repeats, both methods, with plan_bases' per-stage medians
  kd_lookup: the KD-tree matches inside one plan (cKDTree over the reachable voxels, Chebyshev
             metric: a point's own voxel), and the same queries answered by brute force (every
             voxel's distance, numpy argmin)
  irm:       the paper's figure: one nearest-IRM-sample query per fruit over all IRM entries
             (184k), KD-tree vs brute force

Prints a table and, with --json, a JSON line. The machine is shared: compare ratios.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from services.harvest.placement.fruits_and_stations import FruitTarget
from services.harvest.placement.planner import PlanningMaps, WorldContext, plan_bases
from services.sim.worldgen import generate_world

STAGES = ("candidates", "propose", "verify")  # plan_bases' own breakdown of total_ms


def _median_ms(run, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        run()
        times.append((time.perf_counter() - started) * 1e3)
    return statistics.median(times)


def _plans(maps: PlanningMaps, seeds: list[int], repeats: int) -> list[dict]:
    rows = []
    for seed in seeds:
        world = generate_world(seed)
        fruits = [FruitTarget(f.id, f.position, f.tree_id) for f in world.fruits]
        started = time.perf_counter()
        context = WorldContext.build(world, maps)
        context_ms = (time.perf_counter() - started) * 1e3
        for method in ("cover", "paper"):
            config = maps.config.model_copy(update={"method": method})
            plans = [plan_bases(fruits, world, maps, config, context=context)
                     for _ in range(repeats)]
            rows.append({
                "seed": seed, "method": method, "fruits": len(fruits),
                "stations": len(plans[-1].stations),
                "assigned": sum(len(s.fruit_ids) for s in plans[-1].stations),
                "drive_m": round(plans[-1].drive_length_m, 2),
                "total_ms": round(statistics.median(p.timing_ms["total"] for p in plans), 2),
                "kd_ms": round(statistics.median(p.timing_ms["kd_lookup"] for p in plans), 3),
                **{f"{stage}_ms": round(statistics.median(p.timing_ms[stage] for p in plans), 2)
                   for stage in STAGES},
                "world_prep_ms": round(context_ms, 1)})
    return rows


def _kd_vs_brute(points: np.ndarray, queries: np.ndarray, repeats: int,
                 chebyshev_bound: float | None = None) -> dict:
    """Nearest point per query: Euclidean, or Chebyshev within `chebyshev_bound` (as planning
    matches a tcp position to its voxel)."""
    tree = cKDTree(points)
    if chebyshev_bound is None:
        kd = _median_ms(lambda: tree.query(queries), repeats)
        brute = _median_ms(lambda: [np.argmin(np.sum((points - q) ** 2, axis=1))
                                    for q in queries], max(1, repeats // 5))
    else:
        kd = _median_ms(lambda: tree.query(queries, p=np.inf,
                                           distance_upper_bound=chebyshev_bound), repeats)
        brute = _median_ms(lambda: [np.argmin(np.max(np.abs(points - q), axis=1))
                                    for q in queries], max(1, repeats // 5))
    return {"points": len(points), "queries": len(queries), "kd_ms": round(kd, 3),
            "brute_ms": round(brute, 2)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    started = time.perf_counter()
    maps = PlanningMaps.load()
    load_s = time.perf_counter() - started
    rows = _plans(maps, args.seeds, args.repeats)
    rng = np.random.default_rng(0)
    reachable = maps.rmap.voxel_centers[maps.rmap.ri > 0]
    plan_queries = reachable[rng.choice(len(reachable), 800)] + rng.normal(0, 0.02, (800, 3))
    voxel_kd = _kd_vs_brute(reachable, plan_queries, args.repeats,
                            float(maps.rmap.meta["resolution"]) / 2)
    irm_kd = _kd_vs_brute(maps.irm.base_position, rng.normal(0, 0.4, (50, 3)), args.repeats)
    print(f"maps loaded and tables built in {load_s:.1f} s")
    print(f"{'seed':>4} {'method':>6} {'fruits':>6} {'stations':>8} {'assigned':>8} "
          f"{'drive m':>8} {'plan ms':>8} {'kd ms':>6} {'cand ms':>7} {'prop ms':>7} "
          f"{'verif ms':>8} {'world prep ms':>13}")
    for r in rows:
        print(f"{r['seed']:>4} {r['method']:>6} {r['fruits']:>6} {r['stations']:>8} "
              f"{r['assigned']:>8} {r['drive_m']:>8} {r['total_ms']:>8} {r['kd_ms']:>6} "
              f"{r['candidates_ms']:>7} {r['propose_ms']:>7} {r['verify_ms']:>8} "
              f"{r['world_prep_ms']:>13}")
    for name, result in (("plan-sized voxel matches", voxel_kd),
                         ("IRM nearest, 50 fruits", irm_kd)):
        print(f"{name}: {result['queries']} queries over {result['points']} points, KD-tree "
              f"{result['kd_ms']} ms, brute force {result['brute_ms']} ms")
    if args.json:
        print(json.dumps({"load_s": round(load_s, 2), "plans": rows, "voxel_kd": voxel_kd,
                          "irm_kd": irm_kd}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
