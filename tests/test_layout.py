"""The package layout: the command line is at the edge; no library module imports it."""

from __future__ import annotations

import ast
from pathlib import Path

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


def test_cli_is_one_package():
    assert (SRC / "cli" / "__init__.py").is_file()
    assert not (SRC / "keyframes_cli.py").exists()
    assert not (SRC / "editing" / "cli.py").exists() and not (SRC / "viewer" / "cli.py").exists()
    # the check itself sees a relative import of the CLI (it would have caught the old circle)
    assert "kinema.cli.main" in _imported_modules(SRC / "__main__.py")


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """A cycle of ``graph`` (module -> the modules it imports) as a path that ends where it starts, or []."""
    done: set[str] = set()

    def visit(node: str, path: list[str]) -> list[str]:
        if node in path:
            return path[path.index(node) :] + [node]
        if node in done:
            return []
        for nxt in sorted(graph[node]):
            found = visit(nxt, path + [node])
            if found:
                return found
        done.add(node)
        return []

    for node in sorted(graph):
        found = visit(node, [])
        if found:
            return found
    return []


def test_the_viewer_has_no_import_cycles():
    """Every import counts (for type checking and inside functions too): the viewer's modules stack up
    from the camera and the scene to the window, each readable without the ones above it."""
    modules = {}
    for path in sorted((SRC / "viewer").rglob("*.py")):
        parts = ("kinema",) + path.relative_to(SRC).with_suffix("").parts
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    del modules["kinema.viewer"]  # the package itself: every module's parent, importing none of them
    graph = {name: (_imported_modules(path) & modules.keys()) - {name} for name, path in modules.items()}
    assert _cycle(graph) == []
    # the check sees a cycle made of type-checking imports (what the IK mode and the state had)
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


CORE = ("_blocks.py", "errors.py", "figure.py", "kinematics.py", "motion.py", "rotations.py", "skeleton.py")
EDGES = ("kinema.io", "kinema.viewer", "kinema.cli", "kinema.editing", "kinema.plotting", "kinema.keyframes")


def test_the_core_knows_nothing_of_files_screens_or_edits():
    for name in CORE:
        edges = [m for m in _imported_modules(SRC / name) if any(m == e or m.startswith(e + ".") for e in EDGES)]
        assert edges == [], name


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


def test_no_function_of_the_viewer_is_over_100_lines():
    """Long functions are split into named phases (the viewer and its commands; decorators and docstring count)."""
    long = []
    for path in sorted((SRC / "viewer").rglob("*.py")) + [SRC / "cli" / "view.py"]:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                if node.end_lineno - first + 1 > 100:
                    long.append(f"{path.relative_to(SRC)}:{node.lineno} {node.name}")
    assert long == []
