#!/usr/bin/env python
"""Checks that the package's layers only point down: ``python scripts/check_layers.py``.

Every import in ``selfprior_mj/``, ``tasks/`` and ``assets/`` counts, at module level or inside
a function or an ``if TYPE_CHECKING:`` block. A unit is a subpackage of ``selfprior_mj`` (or a
top-level module of it); a unit may import only units of lower layers (:data:`LAYERS`, the
paper's pipeline from the body up), so there is no import cycle. The package root
(``selfprior_mj/__init__.py``) is the façade above them all and nothing imports a name from it.
Prints the layers with what each unit imports; exits 1 naming every import that points up or
sideways.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "selfprior_mj"
SOURCES = {
    PACKAGE: ROOT / PACKAGE,
    f"{PACKAGE}.tasks": ROOT / "tasks",
    f"{PACKAGE}.assets": ROOT / "assets",
}

LAYERS = (
    ("config", "seeds", "provenance", "serialise"),
    ("run_dir", "assets", "body"),
    ("tasks", "render", "babbling"),
    ("encoder", "discrete"),
    ("world_model", "self_prior"),
    ("efe",),
    ("actor_critic",),
    ("training",),
    ("policy",),
    ("evaluation",),
    ("probes",),
    ("habituation",),
    ("sweep",),
    ("cli",),
    ("__main__",),
)
"""Bottom to top: body and task, encoder, world model, self-prior, expected free energy,
actor-critic, training, the trained agent as a policy, evaluation, research probes, habituation
(beyond the paper), grids, the command line."""


def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every Python file of the package."""
    found = {}
    for prefix, folder in SOURCES.items():
        for path in folder.rglob("*.py"):
            parts = path.relative_to(folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join((prefix, *parts))] = path
    return found


def imports(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The package modules that ``name`` imports, wherever in the file."""
    is_package = path.name == "__init__.py"
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                here = name.split(".") if is_package else name.split(".")[:-1]
                here = here[: len(here) - node.level + 1]
                base = ".".join([*here, base] if base else here)
            # ``from a import b``: the module a.b if there is one, else a itself
            targets = [
                f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names
            ]
        else:
            continue
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target.startswith(PACKAGE) and target != name:
                out.add(target)
    return out


def unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "<root>"


def main() -> int:
    known = modules()
    layer_of = {u: i for i, layer in enumerate(LAYERS) for u in layer}
    edges: dict[str, set[str]] = {}
    problems = []
    for name, path in sorted(known.items()):
        source = unit(name)
        for target in imports(name, path, known):
            destination = unit(target)
            if destination == source:
                continue
            edges.setdefault(source, set()).add(destination)
            if destination == "<root>":
                problems.append(f"{name} imports the package root ({target})")
            elif source == "<root>":
                continue
            elif source not in layer_of or destination not in layer_of:
                problems.append(f"{name} -> {target}: {source!r} or {destination!r} has no layer")
            elif layer_of[destination] >= layer_of[source]:
                problems.append(
                    f"{name} imports {target}: layer {layer_of[destination]} "
                    f"({destination}) is not below layer {layer_of[source]} ({source})"
                )
    units = {unit(name) for name in known} - {"<root>"}
    for missing in sorted(units - set(layer_of)):
        problems.append(f"{PACKAGE}.{missing} is in no layer of LAYERS")
    for i, layer in reversed(list(enumerate(LAYERS))):
        for u in layer:
            if u in units:
                print(f"{i:2d} {u:<13} -> {', '.join(sorted(edges.get(u, ()))) or '-'}")
    print(f"   <root>        -> {', '.join(sorted(edges.get('<root>', ())))} (the facade)")
    for problem in problems:
        print(f"error: {problem}", file=sys.stderr)
    if not problems:
        print("the layers only point down: no import cycle")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
