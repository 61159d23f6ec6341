"""The tree's rules, read from the source with `ast`: the layout cannot drift unseen.

No service imports another service's package, and no shared library imports a service: only the
consumers at the top of the tree (`cli/`, the front door; `evaluation/`, the judge; and the
benchmarks) import services' libraries, and nothing the robot runs imports either of the first
two. The simulator's truth stays with the judge: outside `evaluation/` and the simulator that
publishes it, no runtime module names the evaluation keys, uses the truth's messages or imports
the simulator's internals. No two modules import each other, directly or round a longer loop, at
module level or inside a function. No runtime module matches a failure's text: failures carry a
code (schemas.failure) for programs to match.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

ROOT = Path(__file__).resolve().parents[2]
LIBRARIES = ("schemas", "fabric", "deploy", "description", "worldmap")
PACKAGES = (*LIBRARIES, "services", "cli", "evaluation", "benchmarks")
# What the robot runs, and what it is operated with: none of it may read the simulator's truth.
RUNTIME = (*LIBRARIES, "services", "cli")
# The truth's keys and messages: the contract defines them (schemas.keys, schemas.sim), the
# recorder's registry decodes them, the router's access control names who may read them.
TRUTH_NAMES = {"ground_truth", "camera_truth", "contacts_truth", "base_truth", "GroundTruth",
               "CameraTruth", "FruitTruth"}
TRUTH_CONTRACT = {"schemas.keys", "schemas.sim", "schemas.registry", "deploy.access"}
# The simulator as a whole, which a CLI command may start (offline calibration), and the world
# author whose files it reads; every other module of it is the simulator's inside.
SIM_FRONT = {"services.sim", "services.sim.config", "services.sim.node", "services.sim.worldgen"}


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Every project module `name` imports, wherever the import statement stands."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    targets: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            targets.add(base)
            targets.update(f"{base}.{alias.name}" for alias in node.names)
    return {t for t in targets if t in MODULES and t != name}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _service(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == "services" and len(parts) > 1 else None


def test_the_walk_sees_the_imports_it_should() -> None:
    # The rules below are only as good as the walk: check it on modules whose imports we know,
    # a module-level one, a function-level one and an `import x as y`.
    assert "services.harvest.reach.config" in GRAPH["services.harvest.reach.build"]
    assert "services.harvest.reach.cache" in GRAPH["cli.lifecycle"]
    assert "cli.map" in GRAPH["cli.main"]
    assert "evaluation.fruit_truth" in GRAPH["cli.fleet"]


def _top(module: str) -> str:
    return module.split(".")[0]


def test_no_service_imports_another_services_package() -> None:
    foreign = {name: sorted(t for t in targets if _service(t) not in (None, _service(name)))
               for name, targets in GRAPH.items() if _service(name)}
    assert not {name: targets for name, targets in foreign.items() if targets}


def _contract_leaves(graph: dict[str, set[str]]) -> dict[str, list[str]]:
    """What each module of `schemas` imports of ours outside it: the contract every service
    imports stands on nothing else of ours."""
    leaves = {name: sorted(t for t in targets if _top(t) != "schemas")
              for name, targets in graph.items() if _top(name) == "schemas"}
    return {name: targets for name, targets in leaves.items() if targets}


def test_the_contract_imports_no_other_package_of_ours() -> None:
    assert _contract_leaves(GRAPH) == {}


def test_the_contract_rule_sees_a_planted_import() -> None:
    planted = {**GRAPH, "schemas.world": GRAPH["schemas.world"] | {"worldmap.grid"}}
    assert _contract_leaves(planted) == {"schemas.world": ["worldmap.grid"]}


def test_libraries_outside_services_import_no_service() -> None:
    for name in MODULES:
        if _top(name) in LIBRARIES:
            assert not {t for t in GRAPH[name] if _service(t)}, name


def test_only_the_front_door_and_the_judge_import_services() -> None:
    importers = {_top(name) for name, targets in GRAPH.items()
                 if _service(name) is None and any(_service(t) for t in targets)}
    assert importers <= {"cli", "evaluation", "benchmarks"}
    assert "cli" in importers and "evaluation" in importers  # the walk sees them


def test_nothing_the_robot_runs_imports_the_cli_or_the_judge() -> None:
    for name, targets in GRAPH.items():
        if _top(name) in (*LIBRARIES, "services"):
            assert not {t for t in targets if _top(t) in ("cli", "evaluation")}, name
        if _top(name) == "evaluation":
            assert not {t for t in targets if _top(t) == "cli"}, name


def _names(path: Path) -> set[str]:
    """Every identifier, attribute and imported name a module's source uses."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Name):
            found.add(node.id)
        elif isinstance(node, ast.Attribute):
            found.add(node.attr)
        elif isinstance(node, ast.alias):
            found.add(node.name.rpartition(".")[2])
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            found.update(word for word in TRUTH_NAMES if f"/{word}" in node.value)
    return found


def _reads_truth(name: str) -> set[str]:
    sim_inside = {t for t in GRAPH[name] if _service(t) == "sim" and t not in SIM_FRONT}
    return (_names(MODULES[name]) & TRUTH_NAMES) | sim_inside


def test_only_the_judge_and_the_simulator_read_the_truth() -> None:
    readers = {name: sorted(_reads_truth(name)) for name in MODULES
               if _top(name) in RUNTIME and _service(name) != "sim"
               and name not in TRUTH_CONTRACT}
    assert not {name: what for name, what in readers.items() if what}


def test_the_truth_rule_sees_a_reader() -> None:
    # the judge reads both keys and the simulator's inside; the walk must see that
    assert {"ground_truth", "GroundTruth"} <= _reads_truth("evaluation.fruit_truth")
    assert "camera_truth" in _reads_truth("evaluation.calibration")
    assert "contacts_truth" in _reads_truth("evaluation.contact_events")
    assert "base_truth" in _reads_truth("evaluation.localisation_error")
    assert "services.sim.simulator" in _reads_truth("evaluation.labelled_views")


def test_no_import_cycles() -> None:
    # A package imports what its __init__ re-exports, and a submodule import runs the package's
    # __init__ first; neither is a loop between modules, so edges to a module's own ancestors
    # are left out.
    names = sorted(MODULES)
    index = {n: i for i, n in enumerate(names)}
    rows, cols = [], []
    for source, targets in GRAPH.items():
        for target in targets:
            if not source.startswith(target + "."):
                rows.append(index[source])
                cols.append(index[target])
    adjacency = csr_matrix(([1] * len(rows), (rows, cols)), shape=(len(names),) * 2)
    count, labels = connected_components(adjacency, directed=True, connection="strong")
    loops = [[n for n in names if labels[index[n]] == label] for label in range(count)]
    loops = [loop for loop in loops if len(loop) > 1]
    assert not loops, f"modules that import each other: {loops}"


# The forms a failure's text takes where a program could read it: an exception's str(), a reason
# or an error (a field or a variable). Failures carry a code (schemas.failure) for programs; the
# text is for people, and a program that matches it breaks when it is reworded.
FAILURE_TEXTS = {"reason", "error"}
# Zenoh's Timeout error reply, marked with its code in the one place that knows its bytes.
ZENOH_TIMEOUT = b"Timeout"
TIMEOUT_MARKER = "fabric.transport"


def _is_failure_text(node: ast.expr, caught: set[str]) -> bool:
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "str":
        return any(isinstance(a, ast.Name) and a.id in caught for a in node.args)
    if isinstance(node, ast.Attribute):
        return node.attr in FAILURE_TEXTS
    return isinstance(node, ast.Name) and node.id in FAILURE_TEXTS


def _matches_text(node: ast.AST, caught: set[str]) -> bool:
    """`... in text`, `text == "..."`, `text.startswith(...)`, on a failure's text."""
    if isinstance(node, ast.Compare):
        sides = [node.left, *node.comparators]
        for op, left, right in zip(node.ops, sides[:-1], sides[1:], strict=True):
            if isinstance(op, ast.In | ast.NotIn) and _is_failure_text(right, caught):
                return True
            words = [s for s in (left, right) if isinstance(s, ast.Constant) and s.value]
            texts = [s for s in (left, right) if _is_failure_text(s, caught)]
            if isinstance(op, ast.Eq | ast.NotEq) and words and texts:
                return True
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and node.func.attr in ("startswith", "endswith")
            and _is_failure_text(node.func.value, caught))


def text_matches(source: str) -> list[str]:
    """Where `source` decides on a failure's text, not its code: the lines, as written."""
    tree = ast.parse(source)
    caught = {h.name for h in ast.walk(tree) if isinstance(h, ast.ExceptHandler) and h.name}
    found = [ast.get_source_segment(source, node) or "" for node in ast.walk(tree)
             if _matches_text(node, caught)]
    found += [ast.get_source_segment(source, node) or "" for node in ast.walk(tree)
              if isinstance(node, ast.Constant) and node.value == ZENOH_TIMEOUT]
    return found


def test_no_runtime_module_matches_a_failures_text() -> None:
    matches = {name: text_matches(path.read_text()) for name, path in MODULES.items()
               if _top(name) in RUNTIME}
    assert matches.pop(TIMEOUT_MARKER) == ['b"Timeout"']  # named once, and marked there
    assert not {name: found for name, found in matches.items() if found}


@pytest.mark.parametrize("old", [
    'def f(reason):\n    return any(r in reason for r in RESTARTED)',
    'def f(o):\n    return o.reason.startswith("CRS")',
    'try:\n    pass\nexcept E as exc:\n    if RATE_LIMITED not in str(exc):\n        raise',
    'try:\n    pass\nexcept E as exc:\n    if "no reply" not in str(exc):\n        raise',
    'try:\n    pass\nexcept E as exc:\n    ok = "unknown goal" in str(exc)',
    'TIMEOUT = b"Timeout"',
    'def f(r):\n    return r.error == "rate limited"',
])
def test_the_failure_text_rule_sees_the_old_matches(old: str) -> None:
    # each was in the tree before failures carried codes
    assert text_matches(old)


def test_the_failure_text_rule_lets_codes_and_texts_for_people_be() -> None:
    assert not text_matches('try:\n    pass\nexcept E as exc:\n'
                            '    if exc.code is not FailureCode.NO_REPLY:\n'
                            '        raise F(f"not accepted: {exc}") from exc\n'
                            'ok = "x" in str(path) and reason == "" and not error')


MAX_EXECUTOR_FUNCTION_LINES = 40


def _long_functions(package: str, limit: int) -> list[str]:
    """`module.function (lines)` for each function of `package` longer than `limit` lines."""
    found = []
    for name, path in MODULES.items():
        if name == package or name.startswith(package + "."):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    lines = node.end_lineno - node.lineno + 1
                    if lines > limit:
                        found.append(f"{name}.{node.name} ({lines})")
    return found


def test_the_mission_executors_functions_are_short() -> None:
    assert _long_functions("services.control", MAX_EXECUTOR_FUNCTION_LINES) == []


def test_the_length_rule_sees_a_long_function() -> None:
    assert any(f.startswith("services.control.mission.stations (")  # a method, 20-odd lines
               for f in _long_functions("services.control", 5))
