"""Shared test fixtures: where the real data lives, and what a test does when it is missing.

The BVH corpus (54 real files from other tools, with Blender oracles) and the mocap-db clips do not
ship with kinema. They are found here and nowhere else:

- ``KINEMA_BVH_CORPUS``: the corpus folder (default ``../shared/bvh-corpus`` beside the repository);
- ``KINEMA_MOCAP_DB``: the mocap-db folder (default ``../shared/mocap-db``);
- ``KINEMA_ASF_AMC``: the Acclaim sample, CMU subject 01 as ASF/AMC (default ``../shared/asf-amc``).

A test that needs missing data is skipped with a reason that says how to get it; under ``CI=true``
it fails instead, so CI cannot pass on quiet skips. Real files that may ship (CMU clips) live in
``tests/data`` in the corpus's own layout (``oracle/``, ``MANIFEST.tsv``), so reading, FK, writing,
the viewer and editing still run on real data in a plain clone.
"""

from __future__ import annotations

import os
import shutil
from functools import cache
from pathlib import Path
from typing import NoReturn

import pytest
from hypothesis import settings

import kinema

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"  # shipped real files: a small corpus of CMU clips, same layout
CI = os.environ.get("CI", "").strip().lower() in {"1", "true", "yes"}


def _folder(variable: str, default: Path) -> Path:
    value = os.environ.get(variable, "").strip()
    return Path(value).expanduser().resolve() if value else default


# CI runs hypothesis on fixed examples, so a run can be repeated exactly; locally it explores anew each time
settings.register_profile("ci", derandomize=True, print_blob=True)
if CI:
    settings.load_profile("ci")

BVH_CORPUS = _folder("KINEMA_BVH_CORPUS", ROOT.parent / "shared" / "bvh-corpus")
MOCAP_DB = _folder("KINEMA_MOCAP_DB", ROOT.parent / "shared" / "mocap-db")
ASF_AMC = _folder("KINEMA_ASF_AMC", ROOT.parent / "shared" / "asf-amc")


def _missing(message: str, what: str = "missing test data is") -> NoReturn:
    """Skip, or fail under CI=true: CI must not pass because its data (or a program) went missing."""
    if CI:
        pytest.fail(f"{message} [CI=true: {what} a failure]", pytrace=False)
    pytest.skip(message)


def require_corpus() -> Path:
    """The BVH corpus folder; skips (fails in CI) if it is not there."""
    if not BVH_CORPUS.is_dir():
        _missing(
            f"BVH corpus not found at {BVH_CORPUS}: set KINEMA_BVH_CORPUS to a folder of the kinema BVH corpus "
            "(../shared/bvh-corpus in the development setup)"
        )
    return BVH_CORPUS


def require_asf_amc() -> Path:
    """The folder of CMU subject 01 in ASF/AMC (``cmu_01.asf``, ``cmu_01_01.amc``); skips (fails in CI) without it."""
    if not (ASF_AMC / "cmu_01.asf").is_file() or not (ASF_AMC / "cmu_01_01.amc").is_file():
        _missing(
            f"ASF/AMC sample not found at {ASF_AMC}: set KINEMA_ASF_AMC to a folder with CMU subject 01's "
            "cmu_01.asf and cmu_01_01.amc (../shared/asf-amc in the development setup)"
        )
    return ASF_AMC


def require_mocap_db() -> Path:
    """The mocap-db folder; skips (fails in CI) if it is not there."""
    if not MOCAP_DB.is_dir():
        _missing(
            f"mocap-db not found at {MOCAP_DB}: set KINEMA_MOCAP_DB to the kinema mocap-db folder "
            "(../shared/mocap-db in the development setup)"
        )
    return MOCAP_DB


@cache
def shipped_files() -> dict[str, Path]:
    """Real BVH files that ship with the repository, by corpus name: tests/data and the package's sample."""
    files = {p.name: p for p in sorted(DATA.glob("*.bvh"))}
    files[Path(kinema.sample_path()).name] = Path(kinema.sample_path())
    return files


def corpus_file(name: str) -> Path:
    """The corpus file ``name``. Without the corpus, a shipped byte-identical copy (tests/data, the package's
    sample) stands in; any other file skips (fails in CI) with how to get the corpus."""
    if not BVH_CORPUS.is_dir() and name in shipped_files():
        return shipped_files()[name]
    path = require_corpus() / name
    if not path.exists():
        _missing(f"corpus file {name} not found in {BVH_CORPUS} (KINEMA_BVH_CORPUS): is it the kinema BVH corpus?")
    return path


def mocap_file(name: str) -> Path:
    """The mocap-db clip ``name``; skips (fails in CI) if the mocap-db or the clip is missing."""
    path = require_mocap_db() / name
    if not path.exists():
        _missing(f"mocap-db clip {name} not found in {MOCAP_DB} (KINEMA_MOCAP_DB): is it the kinema mocap-db?")
    return path


def bvh_files() -> list[Path]:
    """Files for tests over "every real file": the corpus's BVH files, or tests/data's without the corpus.

    Called at collection to name the parameters; it lists a folder and opens no file.
    """
    folder = BVH_CORPUS if BVH_CORPUS.is_dir() else DATA
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() == ".bvh")


def oracle_path(path: Path) -> Path:
    """Where Blender's FK for ``path`` is stored: ``oracle/NAME.npz`` beside it (corpus and tests/data alike);
    the package's sample has its oracle in tests/data (the package ships no test data)."""
    if path == Path(kinema.sample_path()):
        return DATA / "oracle" / (path.stem + ".npz")
    return path.parent / "oracle" / (path.stem + ".npz")


@pytest.fixture(scope="session")
def corpus() -> Path:
    """The BVH corpus folder (skip, or fail in CI, without it)."""
    return require_corpus()


@pytest.fixture(scope="session")
def mocap_db() -> Path:
    """The mocap-db folder (skip, or fail in CI, without it)."""
    return require_mocap_db()


def pytest_report_header(config) -> list[str]:
    def state(path: Path) -> str:
        return "found" if path.is_dir() else "MISSING"

    return [
        f"kinema test data: BVH corpus {BVH_CORPUS} ({state(BVH_CORPUS)}), mocap-db {MOCAP_DB} ({state(MOCAP_DB)}), "
        f"ASF/AMC {ASF_AMC} ({state(ASF_AMC)})" + ("; CI=true: missing data fails" if CI else ""),
    ]


@pytest.fixture(scope="module")
def mesa_cache(tmp_path_factory):
    """Mesa's shader cache goes to a temporary folder, not the user's home."""
    old = os.environ.get("MESA_SHADER_CACHE_DIR")
    os.environ["MESA_SHADER_CACHE_DIR"] = str(tmp_path_factory.mktemp("mesa-cache"))
    yield
    if old is None:
        os.environ.pop("MESA_SHADER_CACHE_DIR", None)
    else:
        os.environ["MESA_SHADER_CACHE_DIR"] = old


def offscreen_fixture(size: tuple[int, int]):  # noqa: ANN201 - a pytest fixture
    """A module's offscreen renderer of ``size`` (EGL), made once and released after its tests."""

    @pytest.fixture(scope="module")
    def offscreen(mesa_cache):
        from kinema.viewer.offscreen import Offscreen

        off = Offscreen(size)
        yield off
        off.release()

    return offscreen


# The programs a test drives, and the Debian package each comes from (.ci/run installs them).
PROGRAMS = {"Xvfb": "xvfb", "xdotool": "xdotool", "import": "imagemagick", "unzip": "unzip"}


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "programs(*names): outside programs a test runs (skip without; fail in CI)")


def pytest_runtest_setup(item) -> None:
    """A test marked ``programs(...)`` skips when one is not on PATH, and fails under ``CI=true``:
    CI must not pass because the window tests quietly skipped."""
    for mark in item.iter_markers("programs"):
        missing = [name for name in mark.args if shutil.which(name) is None]
        if missing:
            packages = " ".join(sorted({PROGRAMS.get(name, name) for name in missing}))
            _missing(f"needs {', '.join(missing)} on PATH (apt-get install {packages})", "a missing program is")


def need_jax() -> None:
    """JAX and optax (the ``learn`` extra, also in ``test``): skips without them, fails under ``CI=true``."""
    import importlib.util

    for name in ("jax", "optax"):
        if importlib.util.find_spec(name) is None:
            _missing(f"training needs {name} (the learn extra: pip install '.[learn]', or '.[test]')")
