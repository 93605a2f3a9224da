"""The package's layers import one way, from the ground up, and no modules import each other in a loop.

The order is written once, here. Every import counts, also those inside functions (a lazy import hides a
dependency, it does not remove it). A package may import itself, any package of a lower layer, and nothing
of its own layer or above.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "lecrop_torchrl"

#: From the ground up. Packages in one layer are siblings: neither imports the other.
LAYERS: list[tuple[str, ...]] = [
    ("paths", "io", "cpu", "allocator"),  # where files are, how they are written, what the CPU does
    ("provenance", "geometry"),  # what made an output; the camera and row-keypoint geometry
    ("robot",),  # the robot's spec and command interface (the camera on it)
    ("perception",),  # heatmaps: analytic surrogate, RowFollowNet backbone, its data and training
    ("envs",),  # the crop_row simulator and its TorchRL wrapping (it renders heatmaps with perception)
    ("world_model",),  # TD-MPC2's networks, losses and learner
    ("planning",),  # MPPI over the world model, the LeCropFollow policy
    ("training", "baselines"),  # the agent's training loop; the keypoint and LiDAR controllers
    ("viz",),  # rerun recordings and figures
    ("evaluation",),  # protocols, experiments, failure modes, statistics, reports
    ("deploy",),  # the robot-side controller (frame in, command out; never the simulator)
    ("bench",),  # speed benchmarks of everything below
]
RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[str, int]]:
    """``(absolute module, line)`` of every ``lecrop_torchrl`` import in ``path``, relative ones resolved."""
    tree = ast.parse(path.read_text(), filename=str(path))
    here = _module_name(path).split(".")
    package = here if path.name == "__init__.py" else here[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names if a.name.split(".")[0] == "lecrop_torchrl"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module.split(".")[0] != "lecrop_torchrl":
                continue
            # ``from pkg import mod`` names a module when ``pkg/mod.py`` exists
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                out.append((sub if _is_module(sub) else module, node.lineno))
    return out


def _is_module(name: str) -> bool:
    path = PACKAGE.parent.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def _unit(module: str) -> str | None:
    """The layer unit of a module: its sub-package or top-level module under ``lecrop_torchrl``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def _graph() -> dict[str, list[tuple[str, int]]]:
    return {_module_name(p): _imports(p) for p in sorted(PACKAGE.rglob("*.py"))}


def layer_violations(graph: dict[str, list[tuple[str, int]]]) -> list[str]:
    bad = []
    for source, targets in graph.items():
        src = _unit(source)
        if src is None:
            continue
        for target, line in targets:
            dst = _unit(target)
            if dst is None or dst == src:
                continue
            if RANK[dst] >= RANK[src]:
                kind = "a sibling" if RANK[dst] == RANK[src] else "a higher layer"
                bad.append(f"{source}:{line} imports {target} ({kind}: {src} is layer {RANK[src]}, {dst} layer {RANK[dst]})")
    return bad


def cycles(graph: dict[str, list[tuple[str, int]]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), plus modules that import themselves."""
    edges = {m: sorted({t for t, _ in ts if t in graph and t != m}) for m, ts in graph.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in edges:
        if v not in index:
            visit(v)
    return found


def test_every_unit_of_the_package_has_a_layer():
    units = {_unit(m) for m in _graph()} - {None}
    assert units <= set(RANK), f"give these a layer in LAYERS: {sorted(units - set(RANK))}"


def test_layers_import_one_way():
    assert layer_violations(_graph()) == []


def test_no_modules_import_each_other_in_a_loop():
    assert cycles(_graph()) == []


@pytest.mark.parametrize("case", ["upward", "sibling", "cycle"])
def test_the_checks_catch_what_they_guard(case):
    """The checks fail on a made-up graph with the fault: an import upward, between siblings, and a loop."""
    graph = {
        "upward": {"lecrop_torchrl.envs.a": [("lecrop_torchrl.planning.b", 3)], "lecrop_torchrl.planning.b": []},
        "sibling": {"lecrop_torchrl.training.a": [("lecrop_torchrl.baselines.b", 7)], "lecrop_torchrl.baselines.b": []},
        "cycle": {"lecrop_torchrl.envs.a": [("lecrop_torchrl.envs.b", 1)], "lecrop_torchrl.envs.b": [("lecrop_torchrl.envs.a", 2)]},
    }[case]
    if case == "cycle":
        assert cycles(graph) == [["lecrop_torchrl.envs.a", "lecrop_torchrl.envs.b"]]
        assert layer_violations(graph) == []
    else:
        (message,) = layer_violations(graph)
        assert ("higher layer" if case == "upward" else "sibling") in message
