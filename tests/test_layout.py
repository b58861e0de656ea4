"""The package layout: the command line is at the edge; no library module imports it."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np

import kinema

SRC = Path(kinema.__file__).parent


def _imported_modules(path: Path) -> set[str]:
    """Absolute names of the modules ``path`` imports (relative imports resolved)."""
    package = ".".join(("kinema",) + path.relative_to(SRC).with_suffix("").parts)
    if path.name != "__init__.py":
        package = package.rsplit(".", 1)[0]
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
            module = (base + "." + node.module if node.module else base) if node.level else node.module
            names.add(module)
            names |= {f"{module}.{alias.name}" for alias in node.names}
    return names


def test_library_never_imports_the_cli():
    offenders = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC)
        if rel.parts[0] == "cli" or rel.name == "__main__.py":
            continue
        if any(m == "kinema.cli" or m.startswith("kinema.cli.") for m in _imported_modules(path)):
            offenders.append(str(rel))
    assert offenders == []


def test_the_import_check_sees_relative_imports():
    """The checks here read imports themselves: a relative import of the CLI is seen as one."""
    assert "kinema.cli.main" in _imported_modules(SRC / "__main__.py")


CORE = ("_blocks.py", "errors.py", "figure.py", "kinematics.py", "motion.py", "rotations.py", "skeleton.py", "body")
EDGES = ("kinema.io", "kinema.viewer", "kinema.cli", "kinema.editing", "kinema.plotting", "kinema.keyframes")
PACKAGES = ("kinema.ik", "kinema.synthesis", "kinema.physics", "kinema.datasets", "kinema.datasets")


def test_the_core_knows_nothing_of_files_screens_or_edits():
    for name in CORE:
        paths = sorted((SRC / name).rglob("*.py")) if (SRC / name).is_dir() else [SRC / name]
        for path in paths:
            mods = _imported_modules(path)
            edges = [m for m in mods if any(m == e or m.startswith(e + ".") for e in EDGES + PACKAGES)]
            assert edges == [], path


def _module(path: Path) -> str:
    parts = ("kinema",) + path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def test_no_module_imports_itself_through_others():
    """The modules' imports (at the top or in a function) form no cycle: each package's layers
    go one way. Found with scipy's strongly connected components of the import graph."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    paths = sorted(SRC.rglob("*.py"))
    names = [_module(p) for p in paths]
    index = {n: k for k, n in enumerate(names)}
    edges = set()
    for k, path in enumerate(paths):
        for m in _imported_modules(path):
            # "from . import x" names x; "from .a import b" names a (b may be a module or a name)
            while m and m not in index:
                m = m.rpartition(".")[0]
            target = index.get(m)
            if target is not None and target != k and not names[target] == names[k].rpartition(".")[0]:
                edges.add((k, target))
    rows, cols = zip(*edges)
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(names), len(names)))
    count, labels = connected_components(graph, directed=True, connection="strong")
    cycles = [sorted(n for n, label in zip(names, labels) if label == c) for c in range(count)]
    assert [c for c in cycles if len(c) > 1] == []


def test_the_library_never_forks_and_starts_processes_only_for_batches():
    """No fork anywhere (a caller may have threads); processes only in kinema.datasets, the batch
    engine a user asks for workers from (spawned, never forked)."""
    forks = ("os.fork", "os.forkpty", "os.system", "os.spawn", "os.posix_spawn", "os.popen")
    processes = ("subprocess", "multiprocessing", "ProcessPoolExecutor")
    offenders = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC)
        text = path.read_text(encoding="utf-8")
        mods = _imported_modules(path)
        hits = [b for b in forks if b + "(" in text]
        hits += ["fork start method"] if '"fork"' in text or "'fork'" in text else []
        if rel.parts[0] != "datasets":
            hits += [b for b in processes if b in text or any(m.split(".")[0] == b for m in mods)]
        if hits:
            offenders.append((str(rel), hits))
    assert offenders == []


def _module_graph(package: str) -> dict[str, set[str]]:
    """Which of ``package``'s modules each of them imports (at the top or inside a function), the package's
    ``__init__`` left out (it imports them all)."""
    root = SRC.joinpath(*package.split(".")[1:])
    mods = {f"{package}.{p.stem}": p for p in root.glob("*.py") if p.name != "__init__.py"}
    return {m: {x for x in _imported_modules(p) if x in mods and x != m} for m, p in mods.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """One import cycle of ``graph`` (a depth-first search), or ``[]``."""
    state: dict[str, int] = {}  # 1 on the path, 2 done
    path: list[str] = []

    def visit(m: str) -> list[str]:
        state[m] = 1
        path.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return path[path.index(n) :] + [n]
            if n not in state and (found := visit(n)):
                return found
        state[m] = 2
        path.pop()
        return []

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return []


def test_the_ik_package_has_no_import_cycle():
    assert _cycle(_module_graph("kinema.ik")) == []
    # the check sees a cycle where there is one: contacts and metrics before foot locking had its own module
    old = {"a.contacts": {"a.metrics"}, "a.metrics": {"a.contacts"}, "a.twobone": set()}
    assert _cycle(old) == ["a.contacts", "a.metrics", "a.contacts"]
