"""Shared test fixtures: the BVH corpus of real files from other tools (read-only)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

CORPUS = Path(__file__).resolve().parents[2] / "shared" / "bvh-corpus"
ORACLE = CORPUS / "oracle"
CORPUS_FILES = sorted(p for p in CORPUS.glob("*") if p.suffix.lower() == ".bvh") if CORPUS.is_dir() else []


def corpus_file(name: str) -> Path:
    path = CORPUS / name
    if not path.exists():
        pytest.skip(f"corpus file {name} not found at {CORPUS}")
    return path


@pytest.fixture(scope="session")
def corpus() -> Path:
    if not CORPUS.is_dir():
        pytest.skip(f"BVH corpus not found at {CORPUS}")
    return CORPUS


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
