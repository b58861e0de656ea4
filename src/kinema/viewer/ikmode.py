"""IK in the viewer: drag a joint and its chain follows; pin joints; undo; write the edited clip.

The mode edits the selected figure at the shown frame with :func:`kinema.ik.solve` (damped
least squares). A press on a joint grabs it; the cursor then moves it in the plane that faces
the camera through the joint's place at the press. Mouse events only move the target: the
window solves once per drawn frame (:meth:`IKMode.update`), from the last frame's solution
with a few iterations, so a drag costs one short solve per frame however fast the mouse
moves; the release solves to convergence. Pinned joints are the solver's held joints
(``fixed=``); the joints that move are the chain up to the nearest pinned ancestor, or a
chosen number of parents, or (with nothing above pinned) the limb and the way through the
hierarchy to every pinned joint (the body leans, the root moves, the pinned feet stay).

Every drag leaves a key posture at its frame. What is shown, played and written is the
loaded clip displaced through those keys by motion warping (:func:`kinema.editing.motion_warp`,
``Key.whole``) over ``radius`` seconds around each, so an edited frame does not pop out of
its neighbours. Frames farther than ``radius`` from every key, and channels no key changes,
keep the numbers they were read with.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

from .. import editing, ik, sample_path
from ..errors import IKError, KinemaError
from ..io.bvh import write_bvh
from ..motion import Motion

if TYPE_CHECKING:
    from .camera import Camera
    from .scene import Figure

DEFAULT_RADIUS = 0.5  # seconds either side of an edited frame that its displacement reaches
PICK_PIXELS = 12.0  # a press this close to a joint's projected centre (window units) grabs it
DRAG_ITERATIONS = 5  # solver iterations per drawn frame while dragging (a small move converges in 3 or 4)
DRAG_TOLERANCE = 1e-9  # of the figure's height, while dragging (the release solves to the solver's own 1e-12)
RELEASE_ITERATIONS = 40  # at the release: converged when within reach, the closest posture when not
MAX_CHAIN = 12

# marker colours (RGB): pinned joints, the grabbed / clicked joint, the chain the solver moves
PIN_COLOUR = (0.95, 0.15, 0.15)
SELECTED_COLOUR = (1.0, 1.0, 0.25)
CHAIN_COLOUR = (0.35, 0.95, 1.0)
TARGET_COLOUR = (1.0, 1.0, 1.0)


@dataclass(frozen=True)
class Plan:
    """How a joint is dragged: what the solver holds and moves."""

    joint: int
    fixed: tuple[int, ...]  # pinned joints held where they are
    joints: tuple[int, ...] | None  # the joints the solver turns; None: the solver's own choice
    moving: frozenset[int]  # the joints that move (drawn as the chain)
    translate: bool = False  # a root with nothing pinned: the drag moves the whole figure


@dataclass(frozen=True)
class Highlight:
    """What the renderer marks on figure ``figure``: chain bones and joints, pins, the selected joint."""

    figure: int
    chain_bones: np.ndarray  # mask over the figure's bones
    chain_joints: np.ndarray  # joint indices
    pins: np.ndarray  # joint indices
    selected: int | None
    target: np.ndarray | None  # display-space point the dragged joint is pulled toward, when out of reach


@dataclass
class Edits:
    """One figure's IK edits: key postures per frame over the motion as loaded, pins, undo history."""

    original: Motion
    current: Motion
    keys: dict[int, Motion] = field(default_factory=dict)
    history: list[tuple[int, Motion | None]] = field(default_factory=list)  # (frame, its key before)
    pins: set[int] = field(default_factory=set)
    selected: int | None = None
    written: str | None = None
    unsaved: bool = False


@dataclass
class _Drag:
    frame: int
    plan: Plan
    anchor: np.ndarray  # display point on the drag plane under the press
    grab: np.ndarray  # from that point to the joint (a press beside the centre does not jump)
    pull: Pull
    posture: Motion  # the one-frame posture now
    target: np.ndarray | None = None  # display target not yet solved for
    last_target: np.ndarray | None = None
    residual: float = 0.0  # file units
    moved: bool = False


def warp(original: Motion, keys: dict[int, Motion], radius: float) -> Motion:
    """The loaded clip displaced through the key postures (``Key.whole`` each) over ``radius`` seconds.

    Frames farther than ``radius`` from every key keep their numbers (the warp does that), and so
    do joints' rotations and position channels that no key changes (a key that repeats a joint's
    numbers still displaces it by rounding; here it does not).
    """
    if not keys:
        return original
    frames = np.array(sorted(keys))
    warped = editing.motion_warp(original, [editing.Key.whole(int(f), keys[int(f)]) for f in frames], radius=radius)
    values = warped.values.copy()
    source = original.values
    posed = np.concatenate([keys[int(f)].values[:1] for f in frames])
    untouched = (posed == source[frames]).all(axis=0)  # position channels: each axis warps on its own
    for _, _, cols in original.skeleton.rotation_groups:  # a joint's rotation warps as a whole
        untouched[cols] = untouched[cols].all(axis=1, keepdims=True)
    values[:, untouched] = source[:, untouched]
    return warped.replace(values=values)


def _ancestors(skeleton, joint: int) -> list[int]:
    """The joint's ancestors, nearest first."""
    out, p = [], int(skeleton.parents[joint])
    while p >= 0:
        out.append(p)
        p = int(skeleton.parents[p])
    return out


def plan_drag(posture: Motion, joint: int, pins: set[int], chain: int | None) -> Plan:
    """What the solver holds and moves when ``joint`` is dragged (raises :class:`~kinema.errors.IKError`).

    ``chain`` ``None`` is the chain up to the nearest pinned ancestor (the pinned joint turns,
    its place stays); with no pinned ancestor, the limb, and the way through the hierarchy to
    every pinned joint (``ik.solve``'s own choice). A number is that many nearest parents,
    stopping at a pinned one. A pinned joint below the dragged one adds the joints between
    them. A root with nothing pinned is moved whole.
    """
    skel = posture.skeleton
    fixed = tuple(sorted(p for p in pins if p != joint))
    up = _ancestors(skel, joint)
    if not up and not fixed:
        if joint not in skel.position_channels[0]:
            raise IKError(f"joint {skel.names[joint]!r} has no parent and no position channels to move it")
        return Plan(joint, fixed, None, frozenset([joint]), translate=True)
    turning = [p for p in up if skel.rotation_orders[p]]
    base: list[int] | None
    pinned_above = next((p for p in turning if p in pins), None)
    if chain is not None and up:
        base = []
        for p in turning:
            base.append(p)
            if len(base) >= chain or p in pins:
                break
    elif pinned_above is not None:
        base = turning[: turning.index(pinned_above) + 1]
    else:
        base = None
    below = [p for p in fixed if joint in _ancestors(skel, p)]
    if below:  # the joint itself and the way down to each pinned joint below it turn too
        if base is None:
            base = sorted(_moving(posture, joint, fixed, None))
        between = {joint}
        for p in below:
            between.update(a for a in _ancestors(skel, p) if a not in up)
        base = sorted(set(base) | {j for j in between if skel.rotation_orders[j] and j not in below})
    joints = None if base is None else tuple(base)
    return Plan(joint, fixed, joints, frozenset(_moving(posture, joint, fixed, joints)))


def _moving(posture: Motion, joint: int, fixed: tuple[int, ...], joints: tuple[int, ...] | list | None) -> set[int]:
    """The joints ``ik.solve`` moves for this drag (its damped least squares problem's unknowns)."""
    here = posture.world().positions[0, joint]
    problem = ik.DLSProblem(posture, [ik.Target(joint, here)], fixed=fixed, joints=joints)
    return {int(j) for j in problem.rel[problem.dofs.joint]}


class Pull:
    """One drag's solver: the damped least squares problem set up once at the press, solved per frame.

    Each solve starts from the last one's solution; pinned joints are held where they were
    at the press. A root with nothing pinned is moved by its translation instead.
    """

    def __init__(self, posture: Motion, plan: Plan) -> None:
        self.posture, self.plan = posture, plan
        self.problem: ik.DLSProblem | None = None
        if not plan.translate:
            here = posture.world().positions[0, plan.joint]
            self.problem = ik.DLSProblem(posture, [ik.Target(plan.joint, here)], fixed=plan.fixed, joints=plan.joints)
            self.values = self.problem.sub_values[:1].copy()

    def to(self, target: np.ndarray, iterations: int, tolerance: float = 1e-12) -> tuple[Motion, float]:
        """The posture with the joint pulled toward ``target`` (file units), and how far short it is."""
        if self.problem is None:
            trans = self.posture.local_translations().copy()
            trans[0, self.plan.joint] = target
            return self.posture.with_local(translations=trans), 0.0
        frame = np.zeros(1, dtype=np.int64)
        self.values, dist, _ = self.problem.solve(
            frame,
            initial=self.values,
            targets=[ik.Target(self.plan.joint, target)],
            max_iterations=iterations,
            tolerance=tolerance,
        )
        return self.problem.motion_of(self.values, frame), float(np.nan_to_num(dist[0, 0]))


class View(Protocol):
    """What IK mode needs of the viewer (a :class:`~.state.ViewerState` is one): the figure it edits and the
    frame shown, the camera and window it picks and drags through, and where its messages go."""

    camera: Camera
    size: tuple[int, int]  # the window, in the units of cursor positions
    error: str | None  # the message the window shows
    out: Callable[[str], None]  # what is printed

    @property
    def figure(self) -> Figure | None: ...  # the selected figure: the one edited

    @property
    def selected(self) -> int: ...  # its place among the figures shown

    @property
    def shown_frame(self) -> int | None: ...  # the whole frame shown (None: the rest pose)

    def position_of(self, fig: Figure) -> float | None: ...  # the frame position a figure shows now

    def hold_frame(self, frame: int | None = None) -> int: ...  # pause on a whole frame (default the shown one)


class IKMode:
    """The viewer's IK mode: handlers the viewer calls (:class:`View`), edits per figure."""

    def __init__(self, view: View, radius: float = DEFAULT_RADIUS) -> None:
        self.view = view
        self.active = False
        self.radius = radius
        self.chain: int | None = None  # None: up to the nearest pinned joint
        self.outputs: dict[str, str] = {}  # input path -> where its edits are written (--ik-output)
        self.solve_ms = 0.0  # the last drag solve's wall-clock time
        self._edits: dict[Figure, Edits] = {}
        self._drag: _Drag | None = None
        self._plans: dict[tuple, Plan] = {}
        self._said: str | None = None  # the message IK mode showed last (the next IK action clears it)

    def _say(self, message: str) -> None:
        self.view.error = self._said = message

    def _clear(self) -> None:
        if self._said is not None and self.view.error == self._said:
            self.view.error = None
        self._said = None

    # -- figures and their edits ---------------------------------------------------
    def edits(self, fig: Figure | None = None, *, create: bool = True) -> Edits | None:
        """The edits of ``fig`` (default the selected figure)."""
        fig = fig or self.view.figure
        if fig is None:
            return None
        found = self._edits.get(fig)
        if found is None and create:
            found = self._edits[fig] = Edits(fig.motion, fig.motion)
        return found

    def forget(self, keep: list[Figure]) -> None:
        """New figures are shown: those no longer shown take their edits with them; IK mode stays on a frame."""
        self._edits = {f: e for f, e in self._edits.items() if any(f is k for k in keep)}
        self._drag = None
        if self.active and self.view.figure is not None and self.view.figure.num_frames:
            self.view.hold_frame()

    def unsaved(self) -> list[str]:
        """Names of the figures (those shown: :meth:`forget` drops the others) whose edits are not written yet."""
        return [f.name for f, e in self._edits.items() if e.unsaved]

    def output_for(self, fig: Figure) -> str:
        """Where ``fig``'s edits are written: ``--ik-output``, else NAME_ik.bvh beside the input.

        Edits of the bundled sample go to the current directory, not into the package.
        """
        if fig.path in self.outputs:
            return self.outputs[fig.path]
        stem = os.path.splitext(fig.name)[0] + "_ik.bvh"
        if not fig.path or os.path.abspath(fig.path) == os.path.abspath(sample_path()):
            return stem
        return os.path.join(os.path.dirname(fig.path), stem)

    # -- keys ----------------------------------------------------------------------
    def toggle(self) -> None:
        """IK mode on (paused on a whole frame: the one edited) or off."""
        fig = self.view.figure
        self.release()
        self.active = not self.active
        if self.active and fig is not None and fig.num_frames:
            self.view.hold_frame()

    def key(self, name: str, *, shift: bool = False, ctrl: bool = False) -> bool:
        """IK's keys (``i`` always; Ctrl+S and Ctrl+Z when there are edits; the rest in IK mode)."""
        self._clear()
        if name == "i" and not ctrl:
            self.toggle()
        elif ctrl and name == "s":
            self.write()
        elif ctrl and name == "z" or (self.active and name == "u"):
            self.undo()
        elif not self.active or ctrl:
            return False
        elif name == "p":
            self.pin(all_off=shift)
        elif name == "-":
            self.chain = None if self.chain is None or self.chain <= 1 else self.chain - 1
        elif name == "=":
            self.chain = 1 if self.chain is None else min(self.chain + 1, MAX_CHAIN)
        else:
            return False
        return True

    def pin(self, *, all_off: bool = False) -> None:
        """Pin or unpin the selected joint (``all_off``: unpin every joint)."""
        edits = self.edits()
        if edits is None:
            return
        if all_off:
            edits.pins.clear()
        elif edits.selected is None:
            self._say("IK: click a joint first, then p pins it")
        else:
            edits.pins ^= {edits.selected}

    def undo(self) -> None:
        """Take back the last drag of the selected figure."""
        edits, fig = self.edits(), self.view.figure
        if edits is None or fig is None or not edits.history:
            self._say("IK: nothing to undo")
            return
        self.release()
        frame, before = edits.history.pop()
        if before is None:
            edits.keys.pop(frame, None)
        else:
            edits.keys[frame] = before
        self._rebuild(fig, edits)
        self.view.hold_frame(frame)

    def write(self) -> None:
        """Write the selected figure's edited clip as BVH (see :meth:`output_for`)."""
        fig = self.view.figure
        edits = self.edits(create=False)
        if fig is None or edits is None or not edits.keys:
            self._say("IK: nothing edited to write")
            return
        path = self.output_for(fig)
        try:
            write_bvh(edits.current, path)
        except OSError as exc:
            self._say(f"{path}: cannot write: {exc.strerror or exc}")
            return
        edits.written, edits.unsaved = path, False
        self.view.out(f"wrote {path} ({len(edits.keys)} edited frames, spread over {self.radius:g} s)")

    # -- the mouse -------------------------------------------------------------------
    def pick(self, x: float, y: float) -> int | None:
        """The selected figure's joint whose centre shows nearest to window point ``(x, y)``, if close enough."""
        view, fig = self.view, self.view.figure
        if fig is None or not fig.num_frames:
            return None
        pts = fig.points(view.position_of(fig))[: fig.motion.skeleton.num_joints]
        w, h = view.size
        depth = (pts - view.camera.eye) @ -view.camera.offset
        px = view.camera.project(pts, w, h)
        dist = np.linalg.norm(px - [x, y], axis=-1)
        dist[~fig.body[: len(pts)] | (depth <= 0)] = np.inf
        best = int(np.argmin(dist))
        return best if dist[best] <= PICK_PIXELS else None

    def press(self, x: float, y: float) -> bool:
        """A left press at window point ``(x, y)``: grab the joint under it (``False``: none, orbit instead)."""
        view, fig = self.view, self.view.figure
        joint = self.pick(x, y)
        if joint is None or fig is None:
            return False
        self._clear()
        edits = self.edits()
        assert edits is not None
        frame = view.hold_frame()
        edits.selected = joint
        posture = edits.current[frame : frame + 1]
        try:
            plan = self.plan(edits, frame, joint)
            pull = Pull(posture, plan)
        except KinemaError as exc:
            self._say(f"IK: {exc}")
            return True
        shown = fig.points(float(frame))[joint]
        anchor = view.camera.on_plane(x, y, *view.size, shown)
        self._drag = _Drag(frame, plan, anchor, shown - anchor, pull, posture)
        return True

    def plan(self, edits: Edits, frame: int, joint: int) -> Plan:
        """The :class:`Plan` for dragging ``joint`` at ``frame`` with the pins and chain as they are now."""
        key = (edits.original.skeleton, joint, frozenset(edits.pins), self.chain)  # the chain depends on no values
        if key not in self._plans:
            if len(self._plans) > 64:
                self._plans.clear()
            self._plans[key] = plan_drag(edits.current[frame : frame + 1], joint, edits.pins, self.chain)
        return self._plans[key]

    @property
    def dragging(self) -> bool:
        return self._drag is not None

    def move(self, x: float, y: float) -> None:
        """The cursor moved while a joint is held: its new target (solved by :meth:`update`)."""
        d = self._drag
        if d is None:
            return
        d.target = self.view.camera.on_plane(x, y, *self.view.size, d.anchor) + d.grab

    def update(self, iterations: int = DRAG_ITERATIONS) -> bool:
        """Solve toward the latest target, once (the window calls this before each frame); ``True`` if it moved."""
        d, fig = self._drag, self.view.figure
        if d is None or d.target is None or fig is None:
            return False
        d.last_target, d.target = d.target, None
        began = time.perf_counter()
        d.posture, d.residual = d.pull.to(fig.file_points(d.last_target), iterations, DRAG_TOLERANCE)
        d.moved = True
        edits = self.edits()
        assert edits is not None
        values = edits.current.values.copy()
        values[d.frame] = d.posture.values[0]
        fig.edit(edits.current.replace(values=values), np.array([d.frame]))
        self.solve_ms = 1000 * (time.perf_counter() - began)
        return True

    def release(self) -> None:
        """The button is up: solve the last target fully and keep the posture as a key of the clip."""
        d, fig = self._drag, self.view.figure
        if d is None:
            return
        if d.target is not None:
            self.update()
        self._drag = None
        if not d.moved or fig is None:
            return
        if d.last_target is not None and not d.plan.translate:
            d.posture, d.residual = d.pull.to(fig.file_points(d.last_target), RELEASE_ITERATIONS)
        edits = self.edits()
        assert edits is not None
        edits.history.append((d.frame, edits.keys.get(d.frame)))
        edits.keys[d.frame] = d.posture
        self._rebuild(fig, edits)

    def _rebuild(self, fig: Figure, edits: Edits) -> None:
        edits.current = warp(edits.original, edits.keys, self.radius)
        edits.unsaved = bool(edits.keys)  # all undone: the clip is the file's again
        fig.edit(edits.current)

    # -- what is drawn -----------------------------------------------------------------
    def highlight(self) -> Highlight | None:
        """Markers for the selected figure: its chain, pins and selected joint (in IK mode)."""
        view, fig = self.view, self.view.figure
        edits = self.edits(create=False)
        if not self.active or fig is None or edits is None:
            return None
        plan = self._drag.plan if self._drag else None
        frame = view.shown_frame
        if plan is None and edits.selected is not None and frame is not None:
            try:
                plan = self.plan(edits, frame, edits.selected)
            except KinemaError:
                plan = None
        chain = np.array(sorted(plan.moving), dtype=np.int64) if plan else np.zeros(0, np.int64)
        ends = set(chain.tolist()) | ({plan.joint} | set(plan.fixed) if plan else set())
        bones = np.isin(fig.bone_from, chain) & np.isin(fig.bone_to, list(ends))
        target = None
        d = self._drag
        if d is not None and d.last_target is not None and d.residual > 1e-3 * fig.height / fig.scale:
            target = d.last_target
        return Highlight(
            view.selected,
            bones,
            chain,
            np.array(sorted(edits.pins), dtype=np.int64),
            edits.selected,
            target,
        )

    def status_lines(self) -> list[str]:
        """The overlay's IK lines: the keys, the joint and chain, pins, edits and where they go."""
        fig = self.view.figure
        edits = self.edits(create=False) if fig is not None else None
        if fig is None or (not self.active and not (edits and edits.keys)):
            return []
        names = fig.motion.skeleton.names
        lines = []
        if self.active:
            lines.append("IK (i): drag a joint   p pin   -/= chain   u undo   Ctrl+S write")
            chain = "up to a pinned joint (or the limb)" if self.chain is None else f"{self.chain} parents"
            joint = names[edits.selected] if edits and edits.selected is not None else "none (click one)"
            pins = ", ".join(names[p] for p in sorted(edits.pins)) if edits and edits.pins else "none"
            line = f"joint {joint}   chain {chain}   pinned {pins}"
            d = self._drag
            if d is not None and d.moved:
                line += f"   solve {self.solve_ms:.0f} ms"
                if d.residual > 1e-3 * fig.height / fig.scale:
                    line += f"   out of reach by {d.residual * fig.scale / fig.height:.0%} of the height"
            lines.append(line)
        if edits and edits.keys:
            path = _short(self.output_for(fig))
            count = f"{len(edits.keys)} edited frame" + ("s" if len(edits.keys) > 1 else "")
            if edits.unsaved:
                lines.append(f"{count} (spread over {self.radius:g} s), not written: Ctrl+S writes {path}")
            else:
                lines.append(f"{count}, written to {_short(edits.written or '')}")
        return lines


def _short(path: str) -> str:
    """A path as the overlay shows it: relative to the current directory when inside it."""
    rel = os.path.relpath(path) if os.path.isabs(path) else path
    return rel if not rel.startswith("..") else path
