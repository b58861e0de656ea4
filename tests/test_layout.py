"""The package layout: the command line is at the edge; no library module imports it."""

from __future__ import annotations

import ast
import subprocess
import sys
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


def test_the_import_check_sees_relative_imports():
    """The checks here read imports themselves: a relative import of the CLI is seen as one."""
    assert "kinema.cli.main" in _imported_modules(SRC / "__main__.py")


CORE = ("_blocks.py", "errors.py", "figure.py", "kinematics.py", "motion.py", "rotations.py", "skeleton.py", "body")
EDGES = ("kinema.io", "kinema.viewer", "kinema.cli", "kinema.editing", "kinema.plotting", "kinema.keyframes")
PACKAGES = ("kinema.ik", "kinema.synthesis", "kinema.physics", "kinema.datasets", "kinema.retargeting")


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


def _import_graph() -> dict[str, set[str]]:
    """Every module of kinema and the kinema modules it imports (at the top, inside a function or for
    type checking), a package's ``__init__`` left out of its own modules' imports (it imports them)."""
    paths = {_module(p): p for p in sorted(SRC.rglob("*.py"))}
    graph = {}
    for name, path in paths.items():
        targets = set()
        for m in _imported_modules(path):
            while m and m not in paths:  # "from .a import b": b may be a name in a
                m = m.rpartition(".")[0]
            if m and m != name and m != name.rpartition(".")[0]:
                targets.add(m)
        graph[name] = targets
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """One cycle of ``graph`` (module -> the modules it imports) as a path that ends where it starts, or []."""
    state: dict[str, int] = {}  # 1 on the path, 2 done
    path: list[str] = []

    def visit(m: str) -> list[str]:
        state[m] = 1
        path.append(m)
        for n in sorted(graph.get(m, ())):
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


def test_no_module_imports_itself_through_others():
    """kinema's imports form no cycle: each package's layers go one way."""
    assert _cycle(_import_graph()) == []
    # the check sees the cycles that were there (contacts <-> metrics in ik; ikmode -> state -> overlay -> ikmode)
    assert _cycle({"ik.contacts": {"ik.metrics"}, "ik.metrics": {"ik.contacts"}}) == [
        "ik.contacts",
        "ik.metrics",
        "ik.contacts",
    ]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


# the parsers' state machines: one loop over a file's tokens, read in one place
LONG_ALLOWED = {"io/bvh.py"}


def test_no_function_is_over_100_lines():
    """Long functions are split into named phases (decorators and docstrings count)."""
    long = []
    for path in sorted(SRC.rglob("*.py")):
        if str(path.relative_to(SRC)) in LONG_ALLOWED:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                if node.end_lineno - first + 1 > 100:
                    long.append(f"{path.relative_to(SRC)}:{node.lineno} {node.name} ({node.end_lineno - first + 1})")
    assert long == []


def test_the_library_never_forks_and_starts_processes_only_for_batches():
    """No fork anywhere (a caller may have threads); processes only where a user asks for workers
    (spawned, never forked): kinema.datasets, the batch engine, and PPO's environment workers
    (``envs`` > 1), as kinema._blocks' policy says."""
    forks = ("os.fork", "os.forkpty", "os.system", "os.spawn", "os.posix_spawn", "os.popen")
    processes = ("subprocess", "multiprocessing", "ProcessPoolExecutor")
    offenders = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC)
        text = path.read_text(encoding="utf-8")
        mods = _imported_modules(path)
        hits = [b for b in forks if b + "(" in text]
        hits += ["fork start method"] if '"fork"' in text or "'fork'" in text else []
        if rel.parts[0] != "datasets" and str(rel) != "learn/ppo.py":
            hits += [b for b in processes if b in text or any(m.split(".")[0] == b for m in mods)]
        elif "multiprocessing" in text and 'get_context("spawn")' not in text:
            hits += ["multiprocessing without the spawn start method"]
        if hits:
            offenders.append((str(rel), hits))
    assert offenders == []


def test_starting_kinema_its_cli_or_a_batch_worker_imports_no_scipy():
    """scipy takes longer to import than kinema itself; a batch's every worker process and every
    command start without it, and each module imports it where it is used."""
    code = "import sys, kinema, kinema.cli, kinema.datasets.jobs; print([m for m in sys.modules if 'scipy' in m])"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]", done.stdout
