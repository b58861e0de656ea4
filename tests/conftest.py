"""Shared test fixtures: the BVH corpus of real files from other tools (read-only)."""

from __future__ import annotations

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
