"""The import structure of ``src/lere`` (docs/design.md "Layers"): no import circle, no upward import.

Every ``import`` / ``from ... import`` of a ``lere`` module anywhere in a file counts, the ones inside
functions too (a lazy import is still a dependency). Reads the source only; nothing is imported.
"""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

# The layer order of docs/design.md, lowest first; a module may import its own layer and those below.
LAYERS: dict[str, int] = {
    "io": 0, "interrupts": 0, "progress": 0,
    "config": 1, "config_base": 1, "config_scenario": 1, "presets": 1,
    # jobs imports only io and config: it hashes a job's config and imports its trainer by name in the worker,
    # so evolution and experiments (above) share one runner without it depending on them
    "flight": 2, "radio": 2, "jobs": 2, "record": 2,
    # a reward is a function of the step record alone, so rewards sit below the env that fills the record
    "rewards": 3,
    "env": 4,
    "baselines": 5,
    "marl": 6,
    "evolution": 7,
    "experiments": 8,
    "cli": 9, "__main__": 9,
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted((SRC / "lere").rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The lere modules ``name`` imports (``from pkg import sub`` names the submodule when it is one)."""
    found = set()
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package[:len(package) - node.level + 1] + ([node.module] if node.module else []))
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.add(sub if sub in modules else base)
    return {m for m in found if m in modules and m != name}


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def _layer(module: str) -> int | None:
    parts = module.split(".")
    return None if len(parts) == 1 else LAYERS[parts[1]]


def test_every_module_has_a_layer():
    unlayered = sorted({m.split(".")[1] for m in _modules() if "." in m} - set(LAYERS))
    assert not unlayered, f"add these to LAYERS (and docs/design.md 'Layers'): {unlayered}"


def test_no_upward_import():
    upward = sorted((a, b) for a, targets in _graph().items() for b in targets
                    if _layer(a) is not None and _layer(b) is not None and _layer(b) > _layer(a))
    assert not upward, f"upward imports: {upward}"


def test_no_import_circle():
    graph = _graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    circles = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    assert not circles, f"import circles: {circles}"


def test_the_walk_sees_lazy_imports():
    # the known upward import is inside a function: if the walk missed it, the tests above would prove nothing
    assert "lere.rewards" in _graph()["lere.env.uav_env"]
    assert "lere.marl.rollout" in _graph()["lere.evolution.bank"]
