"""The README, as a new user reads it: every file it names as an input is in the repository or
made by a command before it, every link and picture it shows exists, and its example files are
the ones it shows. (Upper-case names such as FILE.bvh are placeholders, $M a folder variable.)"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

from kinema.cli.synthesis import read_path
from kinema.synthesis import read_control

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
FILE = re.compile(r"\.(bvh|toml|json|csv|npz|py|png|gif|mp4|xml|urdf|tsv)$", re.IGNORECASE)
OUTPUT_FLAGS = {"-o", "--output", "--warp", "--report", "--ik-output", "--motion", "-O", "--save-db", "--save-controls"}


def _blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", README, flags=re.S)


def _is_placeholder(name: str) -> bool:
    stem = Path(name).stem
    return any(c.isupper() for c in stem) and stem.upper() == stem or "..." in name or name.startswith("$")


def _writes(words: list[str]) -> set[str]:
    """The files one command line writes: its outputs, and the copy a ``cp`` makes."""
    outputs = {w for before, w in zip([""] + words, words) if before in OUTPUT_FLAGS}
    return outputs | {words[i + 2] for i, w in enumerate(words) if w == "cp" and i + 2 < len(words)}


def _made() -> set[str]:
    """Files the README's commands write, wherever they are."""
    return {
        name
        for block in _blocks("sh")
        for line in block.splitlines()
        for name in _writes(shlex.split(line.split(" #")[0]))
    }


def test_links_and_pictures_exist():
    missing = [
        target
        for target in re.findall(r"\]\(([^)\s]+)\)", README)
        if not re.match(r"[a-z]+://|#|mailto:", target) and not (ROOT / target.split("#")[0]).exists()
    ]
    assert missing == []


def test_commands_name_only_files_in_the_repository():
    missing = []
    made: set[str] = set()  # by the commands before this one
    for block in _blocks("sh"):
        for line in block.splitlines():
            line = line.split(" #")[0].strip()
            words = shlex.split(line)
            if line.startswith(("kinema ", "python ")):
                for before, word in zip([""] + words, words):
                    if before in OUTPUT_FLAGS or word.startswith("-") or not FILE.search(word.split("=")[-1]):
                        continue
                    name = word.split("=")[-1].split(":")[0]
                    if not _is_placeholder(name) and not (ROOT / name).exists() and name not in made:
                        missing.append((line, name))
            made |= _writes(words)
    assert missing == []


def test_python_examples_read_only_files_in_the_repository():
    missing = []
    made = _made()
    for block in _blocks("python"):
        for name in re.findall(r"read_(?:bvh|keyframes)\(\s*\"([^\"]+)\"", block):
            if not _is_placeholder(name) and not (ROOT / name).exists() and name not in made:
                missing.append(name)
    assert missing == []


def test_the_control_file_shown_is_the_example_and_reads():
    shown = [json.loads(b) for b in _blocks("json") if '"keys"' in b]
    assert shown == [json.loads((ROOT / "examples" / "walk.json").read_text(encoding="utf-8"))]
    control = read_control(ROOT / "examples" / "walk.json")
    assert control.duration == 30


def test_the_example_path_reads():
    points = read_path(str(ROOT / "examples" / "path.csv"))
    assert points.shape == (5, 2) and points[0].tolist() == [0.0, 0.0]
