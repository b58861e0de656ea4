"""Make the pictures of the README's "glTF 2.0" section: a corpus walk exported by kinema as .glb and as
a page to share, as Blender's own glTF importer and as headless Chromium show them.

    python docs/make_format_images.py [--tools DIR]   # DIR as .ci/tools fills it (default .ci-tools)

Runs what a user would (printed as it runs), from the clone's root:

    kinema export ../shared/bvh-corpus/mixamo_Joe_Walk-In-Circle.bvh -o walk.glb
    DIR/blender/bin/python scripts/blender_render_gltf.py walk.glb docs/images/gltf_blender.png --frame 200 --fps 60
    kinema export ../shared/bvh-corpus/mixamo_Joe_Walk-In-Circle.bvh -o walk.html
    chromium --headless ... --virtual-time-budget=6000 --screenshot=docs/images/html_page.png walk.html

The exported files go to a temporary folder, not kept. Run it again whenever the export changes.
"""

from __future__ import annotations

import argparse
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tests._chromium import FLAGS  # noqa: E402 - the one list of the flags headless Chromium runs with here

SOURCE = Path("../shared/bvh-corpus/mixamo_Joe_Walk-In-Circle.bvh")
BLENDER_IMAGE = Path("docs/images/gltf_blender.png")
PAGE_IMAGE = Path("docs/images/html_page.png")
CHROMIUM_FLAGS = (  # the tests' headless flags (WebGL through SwiftShader, nothing from the network),
    *FLAGS,  # and 6 s of the page's own time playing before the picture
    "--window-size=1200,720",
    "--virtual-time-budget=6000",
)


def run(*command: str) -> None:
    print(shlex.join(command), flush=True)
    subprocess.run(command, cwd=ROOT, check=True)


def kinema(*args: str) -> None:
    print("kinema", shlex.join(args), flush=True)
    command = [sys.executable, "-c", "import sys; from kinema.cli import main; sys.exit(main())", *args]
    subprocess.run(command, cwd=ROOT, check=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tools", default=str(ROOT / ".ci-tools"), help="the folder .ci/tools filled")
    args = parser.parse_args()
    blender = Path(args.tools) / "blender" / "bin" / "python"
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if not (ROOT / SOURCE).exists():
        sys.exit(f"{SOURCE}: not found (the development corpus, beside the clone)")
    if not blender.exists() or chromium is None:
        sys.exit(f"needs Blender's Python at {blender} and chromium on PATH: run .ci/tools {args.tools}")
    with tempfile.TemporaryDirectory(prefix="kinema-formats-") as tmp:
        glb, page = Path(tmp) / "walk.glb", Path(tmp) / "walk.html"
        kinema("export", str(SOURCE), "-o", str(glb))
        run(str(blender), "scripts/blender_render_gltf.py", str(glb), str(ROOT / BLENDER_IMAGE), "--frame", "200",
            "--fps", "60")  # fmt: skip
        kinema("export", str(SOURCE), "-o", str(page))
        profile = Path(tmp) / "profile"
        run(chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--screenshot={ROOT / PAGE_IMAGE}",
            page.as_uri())  # fmt: skip
    for image in (BLENDER_IMAGE, PAGE_IMAGE):
        print(f"{image}: {(ROOT / image).stat().st_size // 1024} KB")


if __name__ == "__main__":
    main()
