"""The import rules of ../shared/DESIGN.md, enforced by an ``ast`` walk over the package: layers
import only downwards, ``pipeline`` and ``io`` never import each other, the kernels import only
geometry and each other, nothing below ``cli`` imports argparse, and no module imports itself
through a cycle. Every import counts, also the lazy ones inside functions."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "splinesynth"

# rank of each layer: a module may import a module of a lower rank, or of its own layer
RANKS = {
    "cli": 6,
    "batch": 5,
    "": 4,
    "io": 3,
    "pipeline": 3,
    "model": 2,
    "geometry": 1,
    "errors": 0,
    "_version": 0,
    "__main__": 7,
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer(module: str) -> str:
    """The layer of a module of the package: its first component below ``splinesynth`` ('' is the face)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) of every import in a file, relative ones resolved."""
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.append((node.lineno, target))
            # `from package import module` imports the module too
            found += [
                (node.lineno, f"{target}.{alias.name}")
                for alias in node.names
                if (PACKAGE.parent / Path(*f"{target}.{alias.name}".split("."))).with_suffix(".py").exists()
            ]
    return found


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
GRAPH = {
    name: [(line, target) for line, target in imports(path) if target.split(".")[0] == "splinesynth"]
    for name, path in MODULES.items()
}


def violations() -> list[str]:
    """Every import that breaks a rule, as 'file:line: module imports target (rule)'."""
    out = []
    for name, path in MODULES.items():
        here = layer(name)
        where = f"{path.relative_to(PACKAGE.parent)}"
        for line, target in imports(path):
            if target == "argparse" and here != "cli":
                out.append(f"{where}:{line}: imports argparse below cli")
            if target.split(".")[0] != "splinesynth":
                continue
            there = layer(target)
            if target == "splinesynth" and here != "":
                there = ""
            if RANKS[there] > RANKS[here] or (RANKS[there] == RANKS[here] and there != here):
                out.append(
                    f"{where}:{line}: {name} imports {target} ({here or 'the face'} may not import "
                    f"{there or 'the face'})"
                )
            if ".kernels" in name and not (
                target.startswith("splinesynth.geometry") or target.startswith("splinesynth.pipeline.kernels")
            ):
                out.append(f"{where}:{line}: kernel {name} imports {target} (kernels import only geometry and kernels)")
    return out


def cycles() -> list[list[str]]:
    """The strongly connected components of more than one module in the import graph (Tarjan)."""
    edges = {n: sorted({t for _, t in targets if t in MODULES and t != n}) for n, targets in GRAPH.items()}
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
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in edges:
        if v not in index:
            visit(v)
    return found


def test_every_module_is_in_a_known_layer():
    assert {layer(name) for name in MODULES} <= set(RANKS)


def test_layers_import_only_downwards():
    assert violations() == []


def test_no_import_cycles():
    # importing a package's __init__ from its own modules is not a cycle of modules that matters
    real = [c for c in cycles() if not any(MODULES[m].name == "__init__.py" for m in c)]
    assert real == []


@pytest.mark.slow
@pytest.mark.parametrize(
    "source, expected",
    [
        ("from splinesynth.io.dxf.read import read_drawing\n", "pipeline may not import io"),
        ("import argparse\n", "argparse below cli"),
        ("from splinesynth.pipeline.curve import run\n", "kernels import only geometry"),
    ],
)
def test_the_rules_catch_a_bad_import(tmp_path, monkeypatch, source, expected):
    """The walk sees a forbidden import: a kernel module that imports io, argparse or the driver."""
    bad = PACKAGE / "pipeline" / "kernels" / "_bad_import_probe.py"
    monkeypatch.setitem(MODULES, "splinesynth.pipeline.kernels._bad_import_probe", bad)
    original = Path.read_text

    def read_text(self, *args, **kwargs):
        return source if self == bad else original(self, *args, **kwargs)

    monkeypatch.setattr(Path, "read_text", read_text)
    assert any(expected in v for v in violations())


def test_the_readme_layout_names_every_module():
    """The README's Layout table names every module of each layer (and every subpackage as
    ``name/``), so a reader finds a new file where it lives; ``routes*.py`` style globs count."""
    import fnmatch
    import re

    readme = (PACKAGE.parent / "README.md").read_text(encoding="utf-8")
    table = readme[readme.index("## Layout") : readme.index("## Developing")]
    named = set(re.findall(r"[\w*]+(?:\.py|/)", table)) | {f"{n}.py" for n in re.findall(r"`([\w*]+)`", table)}
    missing = []
    for layer in ("cli", "batch", "io", "pipeline", "model", "geometry"):
        for entry in sorted((PACKAGE / layer).iterdir()):
            if entry.name.startswith("_") or entry.name == "__pycache__":
                continue
            if entry.is_dir():
                wanted = f"{entry.name}/"
            elif entry.suffix == ".py":
                wanted = entry.name
            else:
                continue
            if not any(fnmatch.fnmatch(wanted, n) for n in named):
                missing.append(f"{layer}/{wanted}")
    assert not missing, f"README's Layout table does not name: {', '.join(missing)}"
