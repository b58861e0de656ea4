"""The page to share (``kinema export FILE -o clip.html``): one self-contained file, judged in a real browser.

Headless Chromium (Debian's) opens the page from disk over the DevTools protocol (``tests/_chromium.py``)
and is asked what a person would see: the figure on screen (its colour counted in screenshots),
moving while it plays, still when paused, following the timeline; that the page made no request but
for itself and logged no error; and that joint and file names built to break out of the page
(``</script><img src=x onerror=alert(1)>``) stay text: no dialog, no element, shown as written.
The file itself is read with Python's own HTML parser: its Content-Security-Policy hashes match its
inline script and style, and the GLB inside is the glTF writer's.
"""

from __future__ import annotations

import base64
import fnmatch
import hashlib
import html.parser
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import kinema
from kinema.io.gltf import glb_bytes
from kinema.io.html import html_page, write_html

from ._chromium import CDPError, Chromium
from ._tools import require_chromium

PAGE = Path(kinema.__file__).parent / "io" / "page"
W, H = 800, 500
HOSTILE = "</script><img src=x onerror=alert(1)>"


def run(*args):
    return subprocess.run([sys.executable, "-m", "kinema", *map(str, args)], capture_output=True, text=True)


class Parts(html.parser.HTMLParser):
    """What a browser's parser finds in a page: its elements, and each script's and style's text."""

    def __init__(self, text: str) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict]] = []
        self.scripts: list[tuple[dict, str]] = []
        self.styles: list[str] = []
        self._open: tuple[str, dict] | None = None
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag in ("script", "style"):
            self._open = (tag, dict(attrs))

    def handle_data(self, data):
        if self._open:
            tag, attrs = self._open
            (self.scripts.append((attrs, data)) if tag == "script" else self.styles.append(data))

    def handle_endtag(self, tag):
        self._open = None

    def csp(self) -> dict[str, set[str]]:
        meta = next(
            a["content"] for t, a in self.tags if t == "meta" and a.get("http-equiv") == "Content-Security-Policy"
        )
        return {d.split()[0]: set(d.split()[1:]) for d in (p.strip() for p in meta.split(";")) if d}

    def data(self) -> dict:
        return json.loads(next(text for attrs, text in self.scripts if attrs.get("type") == "application/json"))


def sha256_source(text: str) -> str:
    return "'sha256-" + base64.b64encode(hashlib.sha256(text.encode()).digest()).decode() + "'"


def hostile_bvh(path: Path) -> Path:
    """The bundled sample with every joint renamed ``</script><img src=x onerror=alert(k)>``."""
    text = Path(kinema.sample_path()).read_text()
    counter = iter(range(1000))
    renamed = re.sub(
        r"^(\s*(?:ROOT|JOINT)\s+)(\S+)",
        lambda m: m.group(1) + HOSTILE.replace("1", str(next(counter))),
        text,
        flags=re.M,
    )
    path.write_text(renamed)
    return path


@pytest.fixture(scope="module")
def sample():
    return kinema.read_motion(kinema.sample_path())


@pytest.fixture(scope="module")
def pages(tmp_path_factory, sample):
    """Pages made as a user makes them: the sample, the sample without a mesh, and hostile names."""
    folder = tmp_path_factory.mktemp("pages")
    out = {"sample": folder / "sample.html", "sticks": folder / "sticks.html"}
    for name, extra in (("sample", ()), ("sticks", ("--mesh", "none"))):
        done = run("export", kinema.sample_path(), "-o", out[name], *extra)
        assert done.returncode == 0, done.stderr
    hostile_file = hostile_bvh(folder / "<img src=x onerror=alert(1)>.bvh")
    out["hostile"] = folder / "hostile.html"
    done = run("export", hostile_file, "-o", out["hostile"])
    assert done.returncode == 0, done.stderr
    out["hostile_title"] = folder / "hostile_title.html"
    write_html(sample[:60], out["hostile_title"], title=HOSTILE + "\u2028<!--")
    return out


@pytest.fixture(scope="module")
def browser():
    program = require_chromium()
    with Chromium(program) as chromium:
        chromium.page("Emulation.setDeviceMetricsOverride", width=W, height=H, deviceScaleFactor=1, mobile=False)
        yield chromium


def load(browser: Chromium, path: Path) -> None:
    browser.open(path.resolve().as_uri())
    state = browser.wait_until("document.body.dataset.ready || document.body.dataset.state === 'error'")
    message = browser.evaluate("document.getElementById('message').textContent")
    assert state == "1", f"the page did not start: {message}"


def rect(browser: Chromium, selector: str) -> dict:
    return browser.evaluate(
        f"JSON.parse(JSON.stringify(document.querySelector({json.dumps(selector)}).getBoundingClientRect()))"
    )


def scene_part(browser: Chromium, image: np.ndarray) -> np.ndarray:
    """The image above the control bar (the bar's play button is orange too)."""
    return image[: int(rect(browser, "#bar")["top"]) - 2]


def figure_pixels(image: np.ndarray) -> np.ndarray:
    """Mask of the figure's orange: far redder than the blue-grey sky, the grey grid and the shadow."""
    rgb = image.astype(int)
    return (rgb[..., 0] - rgb[..., 2] > 60) & (rgb[..., 0] > 120)


def click(browser: Chromium, x: float, y: float) -> None:
    for kind in ("mousePressed", "mouseReleased"):
        browser.page("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)


def key(browser: Chromium, name: str, code: int) -> None:
    for kind in ("rawKeyDown", "keyUp"):
        browser.page("Input.dispatchKeyEvent", type=kind, key=name, code=name, windowsVirtualKeyCode=code)


def hover_label(browser: Chromium, mask: np.ndarray) -> str:
    """The label shown with the pointer over the figure: tried on up to five pixels deep inside it.

    A pixel whose neighbours two pixels away are all figure too, so that an edge's antialiasing (or a
    pose one frame on, on a loaded machine) cannot put the pointer beside the figure.
    """
    inner = mask.copy()
    for axis in (0, 1):
        for shift in (-2, 2):
            inner &= np.roll(mask, shift, axis=axis)
    ys, xs = np.nonzero(inner)
    assert len(xs), "no pixel deep inside the figure"
    order = np.lexsort((xs, ys))  # row by row, from the middle one outward
    middle = len(order) // 2
    for k in order[[middle, middle // 2, (middle + len(order)) // 2, middle // 4, len(order) - 1 - middle // 4]]:
        browser.page("Input.dispatchMouseEvent", type="mouseMoved", x=float(xs[k]), y=float(ys[k]))
        try:
            return browser.wait_until(
                "!document.getElementById('label').hidden && document.getElementById('label').textContent", timeout=6
            )
        except CDPError:
            continue
    raise AssertionError("no label over five pixels of the figure")


def clock_time(browser: Chromium) -> float:
    """The time the page's clock shows, in seconds."""
    return float(browser.evaluate("document.getElementById('clock').textContent").split(" / ")[0])


def frame_shown(browser: Chromium) -> int:
    return int(browser.evaluate("document.getElementById('timeline').value"))


# -- the file --------------------------------------------------------------------------------------


def test_the_page_is_one_file_with_three_and_the_motion_inside(pages, sample):
    text = pages["sample"].read_text(encoding="utf-8")
    parts = Parts(text)
    # nothing to fetch: no src or href anywhere, no external stylesheet, module or frame
    assert not [(t, a) for t, a in parts.tags if {"src", "href"} & set(a)]
    assert not [t for t, _ in parts.tags if t in ("link", "iframe", "object", "embed", "img", "base")]
    assert [a.get("type") for a, _ in parts.scripts] == ["application/json", None, None]
    assert (
        parts.scripts[1][1] == (PAGE / "three.min.js").read_text()
        and parts.scripts[2][1] == (PAGE / "page.js").read_text()
    )
    data = parts.data()
    assert data["title"] == "cmu_12_01.bvh"
    assert (data["frames"], data["joints"]) == (sample.num_frames, sample.skeleton.num_joints)
    assert data["frame_time"] == sample.frame_time
    assert base64.b64decode(data["glb"]) == glb_bytes(sample)  # the glTF writer's GLB, byte for byte
    assert "Copyright © 2010-" in parts.scripts[1][1] and "Permission is hereby granted" in parts.scripts[1][1]


def test_the_content_security_policy_allows_the_pages_own_inline_code_and_nothing_else(pages):
    parts = Parts(pages["sample"].read_text(encoding="utf-8"))
    head = [t for t, _ in parts.tags[: parts.tags.index(("title", {}))]]
    assert head[:3] == ["html", "head", "meta"] and parts.tags[3][1].get("http-equiv") == "Content-Security-Policy"
    csp = parts.csp()
    assert csp["default-src"] == {"'none'"} and csp["base-uri"] == {"'none'"} and csp["form-action"] == {"'none'"}
    code = [text for attrs, text in parts.scripts if attrs.get("type") != "application/json"]
    assert csp["script-src"] == {sha256_source(t) for t in code}
    assert csp["style-src"] == {sha256_source(t) for t in parts.styles} and len(parts.styles) == 1
    assert not any("unsafe" in source for sources in csp.values() for source in sources)


def test_names_from_the_file_are_json_text_that_no_parser_reads_as_markup(pages, sample):
    text = pages["hostile_title"].read_text(encoding="utf-8")
    parts = Parts(text)
    assert parts.data()["title"] == HOSTILE + "\u2028<!--"  # the title, exactly, once decoded
    assert [t for t, _ in parts.tags].count("script") == 3 and "img" not in [t for t, _ in parts.tags]
    raw = parts.scripts[0][1]
    assert not re.search(r"[<>&\u2028\u2029]", raw), "JSON in the page must escape < > & U+2028/9"
    assert "<img" not in text and text.count("</script") == 3
    glb = base64.b64decode(parts.data()["glb"])  # the joint names travel inside the GLB (base64), as data
    assert glb == glb_bytes(sample[:60])


def test_the_vendored_three_is_minified_licensed_and_says_where_it_came_from():
    code = (PAGE / "three.min.js").read_text()
    note = (PAGE / "THREE.md").read_text()
    licence = (PAGE / "THREE-LICENSE").read_text()
    assert licence.startswith("The MIT License") and "three.js authors" in licence
    assert licence.strip() in code  # every page carries the licence
    assert 'REVISION="188"' in code or "REVISION = '188'" in code or '="188"' in code
    assert "0.188.0" in note and "scripts/vendor_three.py" in note and "sha512-" in note
    assert len(code.encode()) < 800_000 and "@param" not in code  # minified: no doc comments
    assert not re.search(r"</script|<!--|<script", code, re.I)  # safe inside an inline <script>
    used = set(re.findall(r"\bTHREE\.([A-Za-z_]\w*)", (PAGE / "page.js").read_text()))
    assert used <= set(re.findall(r"\w+", note)), (
        "page.js uses a THREE name the bundle lacks: run scripts/vendor_three.py"
    )


def test_the_package_data_ships_the_page():
    if sys.version_info >= (3, 11):
        import tomllib
    else:
        import tomli as tomllib
    root = Path(__file__).resolve().parents[1]
    globs = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["kinema"]
    shipped = [p.relative_to(PAGE.parents[1]).as_posix() for p in PAGE.iterdir() if p.is_file()]
    assert {"io/page/three.min.js", "io/page/THREE-LICENSE", "io/page/page.html"} <= set(shipped)
    assert [f for f in shipped if not any(fnmatch.fnmatch(f, g) for g in globs)] == []


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n")
    cases = [
        (["export", tmp_path / "missing.bvh", "-o", tmp_path / "a.html"], "missing.bvh"),
        (["export", bad, "-o", tmp_path / "b.html"], "bad.bvh:4:"),
        (["export", kinema.sample_path(), "-o", tmp_path / "no" / "such" / "c.html"], "c.html"),
    ]
    for argv, expected in cases:
        done = run(*argv)
        assert done.returncode == 2, (argv, done.stderr)
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and expected in lines[0] and "Traceback" not in done.stderr, done.stderr
    done = run("export", kinema.sample_path(), "-o", tmp_path / "d.html", "--up", "w")  # argparse: usage, then one line
    assert done.returncode == 2 and "argument --up" in done.stderr.splitlines()[-1] and "Traceback" not in done.stderr
    assert not list(tmp_path.glob("*.html")) and not list(tmp_path.glob(".*"))


def test_write_html_writes_whole_or_not_at_all(tmp_path, sample, monkeypatch):
    path = tmp_path / "clip.html"
    path.write_text("old")

    def broken(*args, **kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr("kinema.io.html.glb_page", broken)
    with pytest.raises(RuntimeError):
        write_html(sample, path)
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["clip.html"]
    monkeypatch.undo()
    write_html(sample[:10], path, mesh="none")
    assert Parts(path.read_text(encoding="utf-8")).data()["title"] == "clip"
    assert html_page(sample[:10], title="x").count("<script") == 3


# -- in the browser --------------------------------------------------------------------------------


def quiet(browser: Chromium, url: str) -> None:
    """Since the page was opened: no request but for the page itself, no exception, error or warning logged."""
    requests = [e["params"]["request"]["url"] for e in browser.events if e["method"] == "Network.requestWillBeSent"]
    assert requests == [url]
    errors = [e["params"] for e in browser.events if e["method"] == "Runtime.exceptionThrown"]
    errors += [
        e["params"]["entry"]
        for e in browser.events
        if e["method"] == "Log.entryAdded" and e["params"]["entry"]["level"] == "error"
    ]
    errors += [
        e["params"]
        for e in browser.events
        if e["method"] == "Runtime.consoleAPICalled" and e["params"]["type"] in ("error", "warning")
    ]
    assert not errors


def test_the_page_plays_the_figure_follows_play_pause_and_the_timeline_and_loads_nothing(browser, pages):
    load(browser, pages["sample"])
    first = browser.screenshot()
    mask = figure_pixels(scene_part(browser, first))
    assert mask.sum() > 3000, f"figure not on screen ({mask.sum()} pixels)"
    ys, xs = np.nonzero(mask)
    assert xs.min() > 4 and xs.max() < W - 4 and ys.min() > 4 and ys.max() < mask.shape[0] - 4, "figure cut off"
    assert 0.3 * H < ys.max() - ys.min() < 0.9 * H, "the camera frames the whole figure, not a speck"
    assert browser.evaluate("document.body.dataset.state") == "playing"
    used = set(re.findall(r"\bTHREE\.([A-Za-z_]\w*)", (PAGE / "page.js").read_text()))
    assert used <= set(browser.evaluate("Object.keys(window.KINEMA_THREE)"))  # the bundle has what the page uses
    clock_0, wall_0 = clock_time(browser), time.monotonic()
    time.sleep(1.0)
    second = browser.screenshot()
    moved = np.abs(scene_part(browser, first).astype(int) - scene_part(browser, second).astype(int)).sum(-1) > 30
    assert moved.sum() > 500, "two screenshots a second apart are the same while playing"
    played, waited = (clock_time(browser) - clock_0) % (524 / 120), time.monotonic() - wall_0
    assert abs(played - waited) < 0.4, f"{played:.2f} s of motion played in {waited:.2f} s: not at 1x"

    play = rect(browser, "#play")
    click(browser, play["x"] + play["width"] / 2, play["y"] + play["height"] / 2)
    assert browser.evaluate("document.body.dataset.state") == "paused"
    time.sleep(0.3)
    paused = browser.screenshot()
    time.sleep(0.6)
    assert np.array_equal(scene_part(browser, paused), scene_part(browser, browser.screenshot())), (
        "paused, still moving"
    )

    frame = frame_shown(browser)
    if frame == 523:  # paused on the last frame (a loaded machine's late pause): nothing lies beyond it
        key(browser, "ArrowLeft", 37)
        assert frame_shown(browser) == frame - 1  # one frame back
        frame -= 1
    key(browser, "ArrowRight", 39)
    assert frame_shown(browser) == frame + 1  # one frame on
    bar = rect(browser, "#timeline")
    y = bar["y"] + bar["height"] / 2
    browser.page("Input.dispatchMouseEvent", type="mousePressed", x=bar["x"] + 10, y=y, button="left", clickCount=1)
    browser.page("Input.dispatchMouseEvent", type="mouseMoved", x=bar["x"] + bar["width"] / 2, y=y, button="left")
    browser.page("Input.dispatchMouseEvent", type="mouseReleased", x=bar["x"] + bar["width"] / 2, y=y, button="left")
    middle = frame_shown(browser)
    assert abs(middle - 523 / 2) < 30, f"dragged the timeline to the middle, frame {middle}"
    assert f"frame {middle + 1} / 524" in browser.evaluate("document.getElementById('clock').textContent")
    assert browser.evaluate("document.body.dataset.state") == "paused"
    time.sleep(0.2)
    scrubbed = browser.screenshot()
    assert (
        np.abs(scene_part(browser, scrubbed).astype(int) - scene_part(browser, paused).astype(int)).sum(-1) > 30
    ).sum() > 300
    key(browser, " ", 32)
    assert browser.evaluate("document.body.dataset.state") == "playing"
    browser.evaluate("const s = document.getElementById('speed'); s.value = '2'; s.dispatchEvent(new Event('change'))")
    clock_0, wall_0 = clock_time(browser), time.monotonic()
    time.sleep(1.0)
    played, waited = (clock_time(browser) - clock_0) % (524 / 120), time.monotonic() - wall_0
    assert abs(played - 2 * waited) < 0.6, f"{played:.2f} s of motion played in {waited:.2f} s: not at 2x"
    quiet(browser, pages["sample"].resolve().as_uri())  # all along: not a request, not an error


def test_the_policy_is_enforced_a_script_or_an_image_put_in_the_page_is_refused(browser, pages, tmp_path):
    """A control: the same page with a foreign inline script and a remote image slipped in."""
    text = pages["sample"].read_text(encoding="utf-8")
    planted = '<img src="http://example.com/x.png"><script>window.planted = 1</script>'
    spoiled = tmp_path / "spoiled.html"
    spoiled.write_text(text.replace("<footer", planted + "<footer", 1), encoding="utf-8")
    load(browser, spoiled)
    assert browser.evaluate("window.planted") is None
    refused = [e["params"]["entry"]["text"] for e in browser.events if e["method"] == "Log.entryAdded"]
    assert any("Content Security Policy" in t and "inline" in t and "blocked" in t for t in refused), refused
    assert any("Content Security Policy" in t and "'http://example.com/x.png'" in t for t in refused), refused
    sent = {
        e["params"]["requestId"]: e["params"]["request"]["url"]
        for e in browser.events
        if e["method"] == "Network.requestWillBeSent"
    }
    failed = {
        e["params"]["requestId"]: e["params"].get("blockedReason")
        for e in browser.events
        if e["method"] == "Network.loadingFailed"
    }
    assert {url: failed.get(key) for key, url in sent.items()} == {
        spoiled.resolve().as_uri(): None,
        "http://example.com/x.png": "csp",
    }


def test_hostile_joint_and_file_names_stay_text(browser, pages):
    # the detector works: a dialog opened on purpose is seen
    browser.open("about:blank")
    browser.evaluate("setTimeout(() => alert('control'), 0); 1")
    browser.wait_for_event("Page.javascriptDialogOpening", timeout=5)
    browser.page("Page.handleJavaScriptDialog", accept=True)
    for name in ("hostile_title", "hostile"):
        load(browser, pages[name])
        time.sleep(0.3)
        quiet(browser, pages[name].resolve().as_uri())
        assert not [e for e in browser.events if e["method"] == "Page.javascriptDialogOpening"]
        assert browser.evaluate("document.querySelectorAll('img, iframe, object, embed').length") == 0
        assert browser.evaluate("document.scripts.length") == 3
        title = "<img src=x onerror=alert(1)>.bvh" if name == "hostile" else HOSTILE + "\u2028<!--"
        assert browser.evaluate("document.getElementById('title').textContent") == title
        assert browser.evaluate("document.getElementById('title').childElementCount") == 0
        assert browser.evaluate("document.title") == title + " · kinema"
    # a joint's name under the pointer, shown as written
    key(browser, " ", 32)  # pause
    browser.wait_until("document.body.dataset.state === 'paused'")
    time.sleep(0.3)  # the paused pose drawn
    label = hover_label(browser, figure_pixels(scene_part(browser, browser.screenshot())))
    glb = base64.b64decode(Parts(pages["hostile"].read_text(encoding="utf-8")).data()["glb"])
    size = int.from_bytes(glb[12:16], "little")
    names = {node.get("name") for node in json.loads(glb[20 : 20 + size])["nodes"]}
    # a joint's (or an End Site's) name, as written
    assert label in names and label.startswith("</script><img src=x onerror=alert("), label
    assert browser.evaluate("document.getElementById('label').childElementCount") == 0
    assert not [e for e in browser.events if e["method"] == "Page.javascriptDialogOpening"]


def test_a_motion_without_a_mesh_is_drawn_as_a_stick_figure(browser, pages, sample):
    glb = base64.b64decode(Parts(pages["sticks"].read_text(encoding="utf-8")).data()["glb"])
    assert glb == glb_bytes(sample, mesh="none")  # --mesh reaches the GLB
    load(browser, pages["sticks"])
    mask = figure_pixels(scene_part(browser, browser.screenshot()))
    assert mask.sum() > 300, f"stick figure not on screen ({mask.sum()} pixels)"
