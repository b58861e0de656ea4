"""Motion graphs (Kovar, Gleicher and Pighin 2002): transitions between clips, random walks and path following.

A *transition* ``a -> b`` leaves row ``a`` (a frame of a clip, as :mod:`.database` holds it),
blends the ``window`` frames from ``a`` on into the ``window`` frames from ``b`` on, and goes on
from ``b + window``. Its cost is the distance between those two windows of joint positions after
the best alignment of one onto the other in the ground plane (a turn about the up axis and a
shift along the ground, in closed form), as a root-mean-square per point in metres. Candidates
are the local minima of that distance over all pairs of frames that are under ``threshold``; the
graph keeps the largest strongly connected component of frames and transitions
(:func:`scipy.sparse.csgraph.connected_components`), so every walk can go on for ever.

The distances of all pairs are whole-array: blocks of rows against all rows, from Gram matrices
of the frames' point coordinates summed along the window's diagonal. Walks are assembled with the
core's :func:`kinema.editing.transition` (root alignment and a blend in the ground frame).
Choosing a walk is sequential by nature: a random walk draws at each frame with a choice, path
following searches (branch and bound) a horizon of choices ahead and commits to the first ones.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.ndimage import minimum_filter
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from ..body.ground import ground_axes, to_heading_frame, wrap_angle
from ..editing.blending import smoothstep, transition
from ..editing.root import body_frame
from ..motion import Motion
from .database import Database, read_archive, write_archive
from .errors import SynthesisError

FORMAT = "kinema-motion-graph"
VERSION = 1
WINDOW = 1 / 3  # seconds blended at a transition
THRESHOLD = 0.07  # metres: largest root-mean-square point distance of a transition
MIN_GAP = 1.0  # seconds: a transition within one clip must skip at least this much
BLOCK = 256  # rows of the distance matrix computed at once
BRANCHES = 4  # path following: the cheapest transitions tried from a row
RUN = 4  # path following: frames played on before the next choice
MAX_EXPANSIONS = 20000  # path following: choices expanded per plan before the best found so far is taken


def _ground_points(db: Database) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every row's joint positions in its clip's own world, in metres: forward and left ground
    coordinates ``(N, J)`` and heights ``(N, J)``."""
    pos = db.clip_positions * db.metres_per_unit
    centre = np.stack([pos[a:b, :].reshape(-1, 3).mean(0) for a, b in zip(db.starts[:-1], db.starts[1:])])
    pos = pos - centre[db.clip_of][:, None]  # each clip moved rigidly near the origin: smaller sums, same distances
    forward, left = ground_axes(db.up)
    return pos @ forward, pos @ left, (pos + centre[db.clip_of][:, None]) @ db.up.vector


def _window_sums(gram: np.ndarray, k: int, rows: int) -> np.ndarray:
    """``sum_m gram[a + m, b + m]`` for ``a < rows`` and every ``b`` with room for ``k`` frames."""
    cols = gram.shape[1] - k + 1
    out = np.zeros((rows, cols), dtype=gram.dtype)
    for m in range(k):  # a loop over the window's frames, each a whole block
        out += gram[m : m + rows, m : m + cols]
    return out


class WindowDistances:
    """Aligned distances between windows of ``window`` rows of a database (metres, RMS per point).

    The distance between the windows starting at rows ``a`` and ``b`` is the root-mean-square distance
    of their joints, frame by frame, after the turn about the up axis and the shift along the ground
    that bring ``b``'s window nearest ``a``'s (closed form, Kovar et al. 2002): with ground points as
    complex numbers ``c`` and heights ``y``, the squared sum is ``|c_a - mean|^2 + |c_b - mean|^2 -
    2 |sum (c_a - mean) conj(c_b - mean)| + |y_a - y_b|^2``. :meth:`block` computes rows ``lo:hi``
    against every window at once.
    """

    def __init__(self, db: Database, window: int) -> None:
        self.window = k = int(window)
        self.x, self.z, self.y = x, z, y = _ground_points(db)
        self.rows, joints = x.shape
        self.points = k * joints
        self.starts = self.rows - k + 1
        ones = np.ones(k)

        def windowed(values: np.ndarray) -> np.ndarray:  # sums over the window starting at each row
            return np.convolve(values, ones, "valid")

        self.sq = windowed(np.einsum("nj,nj->n", x, x) + np.einsum("nj,nj->n", z, z))
        self.sy = windowed(np.einsum("nj,nj->n", y, y))
        self.cx = windowed(x.sum(axis=1)) / self.points
        self.cz = windowed(z.sum(axis=1)) / self.points
        self.spread = self.sq - self.points * (self.cx**2 + self.cz**2)

    def block(self, lo: int, hi: int) -> np.ndarray:
        """Distances ``(hi - lo, starts)`` from the windows starting at rows ``lo:hi`` to every window."""
        k, x, z, y = self.window, self.x, self.z, self.y
        rows = hi - lo
        span = slice(lo, hi + k - 1)
        cx, cz, n = self.cx, self.cz, self.points
        re = _window_sums(x[span] @ x.T + z[span] @ z.T, k, rows)
        re -= n * (cx[lo:hi, None] * cx[None] + cz[lo:hi, None] * cz[None])
        im = _window_sums(z[span] @ x.T - x[span] @ z.T, k, rows)
        im -= n * (cz[lo:hi, None] * cx[None] - cx[lo:hi, None] * cz[None])
        d = self.sy[lo:hi, None] + self.sy[None] - 2.0 * _window_sums(y[span] @ y.T, k, rows)
        d += self.spread[lo:hi, None] + self.spread[None]
        d -= 2.0 * np.hypot(re, im)
        np.maximum(d, 0.0, out=d)
        d /= n
        return np.sqrt(d, out=d)


def transition_distances(
    db: Database, window: int, threshold: float, min_gap: int, block: int = BLOCK
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Transitions ``a -> b`` (rows ``(T,)`` each) and their costs (metres, RMS per point): the local
    minima under ``threshold`` of the aligned window distance (:class:`WindowDistances`), over every
    pair of windows inside clips (a window within ``min_gap`` frames of itself in one clip is no
    transition)."""
    dist = WindowDistances(db, window)
    k, n, starts = window, dist.rows, dist.starts
    clip = db.clip_of
    stop = db.starts[db.clip_of + 1]  # each row's clip end
    # a window from row a must stay in its clip; the destination must also leave a frame to go on from
    src_ok = (np.arange(n) + k <= stop)[:starts]
    dst_ok = (np.arange(n) + k < stop)[:starts]
    found_a, found_b, found_d = [], [], []
    b_idx = np.arange(starts)
    for a0 in range(0, starts, block):  # blocks of rows, each against all rows
        lo, hi = max(a0 - 1, 0), min(a0 + block + 1, starts)  # one row of halo for the local minima
        d = dist.block(lo, hi)
        a_idx = np.arange(lo, hi)[:, None]
        bad = ~(src_ok[lo:hi, None] & dst_ok[None])
        bad |= (clip[lo:hi, None] == clip[None, :starts]) & (np.abs(a_idx - b_idx) < min_gap)
        d[bad] = np.inf
        minima = (d <= minimum_filter(d, size=3, mode="constant", cval=np.inf)) & (d <= threshold)
        inner = slice(a0 - lo, a0 - lo + min(block, starts - a0))
        ia, ib = np.nonzero(minima[inner])
        found_a.append(ia + a0)
        found_b.append(ib)
        found_d.append(d[inner][ia, ib])
    return np.concatenate(found_a), np.concatenate(found_b), np.concatenate(found_d)


@dataclass(eq=False)
class Walk:
    """A walk through a graph: its first row, the transitions it takes (indices), and its length in frames."""

    start: int
    transitions: list[int] = field(default_factory=list)
    frames: int = 0
    search_ms: list[float] = field(default_factory=list)


@dataclass(eq=False)
class MotionGraph:
    """Transitions between the rows of a database, pruned to its largest strongly connected component.

    ``sources[i] -> targets[i]`` with ``costs[i]`` (metres); ``keep (N,)`` marks the rows of the
    component. Build with :func:`build_graph`; files: :func:`write_graph`, :func:`read_graph`.
    """

    db: Database
    window: int
    threshold: float
    sources: np.ndarray
    targets: np.ndarray
    costs: np.ndarray
    keep: np.ndarray
    candidates: int = 0  # transitions found before pruning

    @property
    def num_transitions(self) -> int:
        return len(self.sources)

    @cached_property
    def natural(self) -> np.ndarray:
        """Each kept row's next row in its clip if that is kept too, else -1 ``(N,)``."""
        nxt = self.db.next_row.copy()
        ok = (nxt >= 0) & self.keep
        ok[ok] &= self.keep[nxt[ok]]
        return np.where(ok, nxt, -1)

    @cached_property
    def leaving(self) -> list[np.ndarray]:
        """The transitions leaving each row (indices, by cost)."""
        order = np.lexsort((self.costs, self.sources))
        bounds = np.searchsorted(self.sources[order], np.arange(self.db.num_rows + 1))
        return [order[bounds[r] : bounds[r + 1]] for r in range(self.db.num_rows)]

    @cached_property
    def body_path(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The body joint's ground frames as :func:`kinema.editing.transition` aligns them: per row its step
        to the next row ``(N, 2)`` (metres, forward/left of its own heading) and turn ``(N,)``, and where
        it is from the row's ground frame ``(N, 2)`` (metres, forward/left) and its heading from it ``(N,)``."""
        db = self.db
        q, t = db.world_transforms(db.quats, db.trans, db.place, db.heading)
        g, head = body_frame(db.template, q, t, db.up)
        nxt = np.where(db.next_row >= 0, db.next_row, np.arange(db.num_rows))
        step = to_heading_frame(g[nxt] - g, head, db.up) * db.metres_per_unit
        forward, left = ground_axes(db.up)
        off = to_heading_frame(g - db.place, db.heading, db.up) * db.metres_per_unit
        last = db.next_row < 0
        turn = np.where(last, 0.0, wrap_angle(head[nxt] - head))
        step[last] = step[np.maximum(np.flatnonzero(last) - 1, 0)]
        return (
            np.stack([step @ forward, step @ left], 1),
            turn,
            np.stack([off @ forward, off @ left], 1),
            wrap_angle(head - db.heading),
        )

    def choices(self, row: int, most: int | None = None) -> list[int]:
        """What a walk at ``row`` may do: ``-1`` play on, or a transition's index (the ``most``
        cheapest transitions, when given)."""
        leaving = self.leaving[row] if most is None else self.leaving[row][:most]
        return ([-1] if self.natural[row] >= 0 else []) + [int(i) for i in leaving]

    # -- walks -----------------------------------------------------------------------------------
    def random_walk(self, frames: int, seed: int = 0, start: int | None = None) -> Walk:
        """A walk of ``frames`` frames choosing uniformly among the choices at each row (seeded: the same
        walk every run). Sequential by nature: a loop over the rows where there is a choice."""
        rng = np.random.default_rng(seed)
        row = int(np.flatnonzero(self.keep)[0]) if start is None else int(start)
        if not self.keep[row]:
            raise SynthesisError(f"row {row} is not in the graph's strongly connected component")
        walk = Walk(row)
        done = 0
        while done < frames:
            options = self.choices(row)
            pick = options[int(rng.integers(len(options)))] if len(options) > 1 else options[0]
            if pick < 0:
                row, done = int(self.natural[row]), done + 1
            else:
                walk.transitions.append(pick)
                row, done = int(self.targets[pick]) + self.window, done + self.window
        walk.frames = frames
        return walk

    def rows(self, walk: Walk) -> np.ndarray:
        """The row each frame of a walk plays ``(frames,)`` (a blended frame: the row it blends into)."""
        out, row, k = [], walk.start, self.window
        for i in walk.transitions:
            a, b = int(self.sources[i]), int(self.targets[i])
            out.append(np.arange(row, a))
            out.append(np.arange(b, b + k))
            row = b + k
        out.append(row + np.arange(max(walk.frames - sum(len(o) for o in out), 0)))
        return np.concatenate(out)[: walk.frames]

    def motion(self, walk: Walk, place: np.ndarray | None = None, heading: float = 0.0) -> Motion:
        """The walk as a motion: its clip pieces joined by :func:`kinema.editing.transition` (root
        aligned, blended over the window), starting at ground frame ``place``/``heading`` (default:
        where its first row is in its clip)."""
        db, k = self.db, self.window
        segments, row = [], walk.start
        for i in walk.transitions:
            a, b = int(self.sources[i]), int(self.targets[i])
            segments.append((row, a + k))
            row = b
        played = sum(s1 - s0 for s0, s1 in segments) - k * len(walk.transitions)
        blended = k if walk.transitions else 0  # the last piece starts with the last transition's window
        segments.append((row, row + blended + max(walk.frames - played, 1)))

        def piece(s0: int, s1: int, first: bool = False) -> Motion:
            p, h = db.place[s0:s1], db.heading[s0:s1]
            if first and place is not None:
                turn = heading - h[0]
                c, s = np.cos(turn), np.sin(turn)
                forward, left = ground_axes(db.up)
                rel = p - p[0]
                f, lft = rel @ forward, rel @ left
                p = place + (c * f - s * lft)[:, None] * forward + (s * f + c * lft)[:, None] * left
                h = h + turn
            return db.motion(db.quats[s0:s1], db.trans[s0:s1], p, h)

        out = piece(*segments[0], first=True)
        done: list[np.ndarray] = []
        for s0, s1 in segments[1:]:  # a loop over transitions; each joins two short pieces
            joined = transition(out[out.num_frames - k :], piece(s0, s1), k, up=db.up)
            done.append(out.values[: out.num_frames - k])
            out = joined
        done.append(out.values)
        values = np.concatenate(done)[: walk.frames]
        return out.replace(values=values)

    # -- path following ----------------------------------------------------------------------------
    def follow(
        self,
        target: Callable[[np.ndarray, np.ndarray], np.ndarray],
        frames: int,
        *,
        start: int | None = None,
        place: np.ndarray | None = None,
        heading: float = 0.0,
        horizon: float = 2.0,
        commit: float = 0.5,
    ) -> Walk:
        """The walk whose root stays closest to a target, by branch and bound over ``horizon`` seconds
        of choices, committing ``commit`` seconds at a time (Kovar et al. 2002, section 5).

        ``target(t, s)`` gives the point (metres, ground coordinates forward/left of
        :func:`.features.ground_axes`) the root should be at for frames ``t`` after walking ``s``
        metres; the cost of a walk is the sum of its squared distances to them. The root followed is
        the body joint on the ground, stepping and turning as :func:`kinema.editing.transition` joins
        the pieces (so the search sees the path the assembled walk takes). ``place`` and ``heading``
        put the first row's ground frame, as :meth:`motion` does.
        """
        db = self.db
        row = int(np.flatnonzero(self.keep)[0]) if start is None else int(start)
        pos, head = self._start(row, place, heading)
        walk = Walk(row)
        t, s = 0, 0.0
        span, keep_frames = max(int(round(horizon * db.fps)), 1), max(int(round(commit * db.fps)), 1)
        while t < frames:  # plan a horizon, commit its start, plan again
            began = time.perf_counter()
            plan = self._best_plan(target, (row, pos, head, t, s), min(t + span, frames), span)
            committed = 0
            for pick, nxt, p, h, t1, s1, n in plan:
                if pick >= 0:
                    walk.transitions.append(pick)
                row, pos, head, t, s = nxt, p, h, t1, s1
                committed += n
                if committed >= keep_frames:
                    break
            walk.search_ms.append((time.perf_counter() - began) * 1e3)
            if not plan:
                break
        walk.frames = t
        return walk

    def _best_plan(
        self, target: Callable[[np.ndarray, np.ndarray], np.ndarray], state: tuple, until: int, span: int
    ) -> list[tuple]:
        """Branch and bound: the choices from ``state`` (row, position, heading, frame, arc length) to
        frame ``until`` whose frames stay closest to ``target``, each as ``(pick, next row, position,
        heading, frame, arc length, frames played)``."""
        best: list = [np.inf, [], 0]

        def search(row: int, pos: np.ndarray, head: float, t0: int, s0: float, cost: float, plan: list) -> None:
            if cost >= best[0] or (best[2] >= MAX_EXPANSIONS and best[1]):
                return  # bound: this branch is already worse than a complete one (or the budget is spent)
            if t0 >= until:
                best[0], best[1] = cost, list(plan)
                return
            best[2] += 1
            children = []
            for pick in self.choices(row, BRANCHES):
                nxt, st, tu = self._advance(row, pick, span)
                n = min(len(st), until - t0)
                pts, after, h = self._path(pos, head, st[:n], tu[:n])
                moved = np.linalg.norm(np.diff(np.vstack([pts, after]), axis=0), axis=1)
                arc = s0 + np.concatenate([[0.0], np.cumsum(moved)[:-1]])
                err = float(((pts - target(t0 + np.arange(n), arc)) ** 2).sum())
                children.append((err, pick, nxt, after, h, t0 + n, float(s0 + moved.sum()), n))
            children.sort(key=lambda c: c[0])  # the closest first: a good bound early prunes the rest
            for err, pick, nxt, after, h, t1, s1, n in children:
                plan.append((pick, nxt, after, h, t1, s1, n))
                search(nxt, after, h, t1, s1, cost + err, plan)
                plan.pop()

        row, pos, head, t, s = state
        search(row, pos, head, t, s, 0.0, [])
        return best[1]

    def _start(self, row: int, place: np.ndarray | None, heading: float) -> tuple[np.ndarray, float]:
        """Where the body joint is on the ground (metres, forward/left) and its heading, with ``row``'s
        ground frame put at ``place``/``heading``."""
        _, _, offset, twist = self.body_path
        at = np.zeros(2) if place is None else np.asarray(place, dtype=np.float64)
        c, sn = np.cos(heading), np.sin(heading)
        pos = at + np.array([c * offset[row, 0] - sn * offset[row, 1], sn * offset[row, 0] + c * offset[row, 1]])
        return pos, float(heading) + float(twist[row])

    def _advance(self, row: int, pick: int, span: int) -> tuple[int, np.ndarray, np.ndarray]:
        """The row after a choice, and the body's steps ``(n, 2)`` and turns ``(n,)`` after each frame it
        plays (the first frame is where the walk is): playing on goes to the next row with a choice (at
        most ``span`` frames); a transition mixes its window's steps as :func:`kinema.editing.transition`."""
        steps, turns, _, _ = self.body_path
        if pick < 0:
            stop = int(self.natural[row])
            while self.natural[stop] >= 0 and stop - row < span and (len(self.leaving[stop]) == 0 or stop - row < RUN):
                stop = int(self.natural[stop])  # play on at least RUN frames, to the next row with a choice
            return stop, steps[row:stop], turns[row:stop]
        k = self.window
        w = smoothstep(np.arange(1, k + 1) / (k + 1))
        between = 0.5 * (w[1:] + w[:-1])
        a, b = int(self.sources[pick]), int(self.targets[pick])
        st = (1 - between[:, None]) * steps[a : a + k - 1] + between[:, None] * steps[b : b + k - 1]
        tu = (1 - between) * turns[a : a + k - 1] + between * turns[b : b + k - 1]
        return b + k, np.concatenate([st, steps[b + k - 1 : b + k]]), np.concatenate([tu, turns[b + k - 1 : b + k]])

    @staticmethod
    def _path(pos: np.ndarray, head: float, st: np.ndarray, tu: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """The played frames' ground positions ``(n, 2)``, and the position and heading after the last."""
        h = head + np.concatenate([[0.0], np.cumsum(tu)])
        c, sn = np.cos(h[:-1]), np.sin(h[:-1])
        world = np.stack([c * st[:, 0] - sn * st[:, 1], sn * st[:, 0] + c * st[:, 1]], 1)
        pts = pos + np.concatenate([np.zeros((1, 2)), np.cumsum(world, axis=0)])
        return pts[:-1], pts[-1], float(h[-1])

    def body_ground_path(self, walk: Walk, place: np.ndarray | None = None, heading: float = 0.0) -> np.ndarray:
        """The body joint's ground positions ``(frames, 2)`` (metres, forward/left) that :meth:`follow`
        predicts for a walk, placed as :meth:`motion` places it."""
        pos, head = self._start(walk.start, place, heading)
        row, out = walk.start, []
        for pick in walk.transitions:
            a = int(self.sources[pick])
            pts, pos, head = self._path(pos, head, *self._natural_run(row, a))
            out.append(pts)
            row, st, tu = self._advance(a, pick, 0)
            pts, pos, head = self._path(pos, head, st, tu)
            out.append(pts)
        remaining = max(walk.frames - sum(len(o) for o in out), 0)
        out.append(self._path(pos, head, *self._natural_run(row, row + remaining))[0])
        return np.concatenate(out)[: walk.frames]

    def _natural_run(self, row: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
        steps, turns, _, _ = self.body_path
        return steps[row:stop], turns[row:stop]


def write_graph(graph: MotionGraph, path: str | os.PathLike) -> None:
    """Write a graph (with its database) to one ``.npz``, whole or not at all."""
    meta, arrays = graph.db.to_arrays()
    head = {"format": FORMAT, "version": VERSION, "window": graph.window, "threshold": graph.threshold}
    head |= {"candidates": graph.candidates, "database": meta}
    edges = {"graph_sources": graph.sources, "graph_targets": graph.targets, "graph_costs": graph.costs}
    write_archive(path, head, {**arrays, **edges, "graph_keep": graph.keep})


def read_graph(path: str | os.PathLike) -> MotionGraph:
    """A graph :func:`write_graph` wrote; a file that is not one is a :class:`SynthesisError`."""
    meta, arrays = read_archive(path, FORMAT, VERSION, "motion graph")
    return MotionGraph(
        Database.from_arrays(meta["database"], arrays),
        int(meta["window"]),
        float(meta["threshold"]),
        arrays["graph_sources"],
        arrays["graph_targets"],
        arrays["graph_costs"],
        arrays["graph_keep"],
        int(meta["candidates"]),
    )


def build_graph(
    db: Database, *, window: float = WINDOW, threshold: float = THRESHOLD, min_gap: float = MIN_GAP
) -> MotionGraph:
    """The motion graph of a database's clips: transitions under ``threshold`` metres (RMS per point)
    between windows of ``window`` seconds, at least ``min_gap`` seconds apart within a clip, pruned to
    the largest strongly connected component."""
    k = max(int(round(window * db.fps)), 2)
    if np.diff(db.starts).max() < 2 * k + 1:
        raise SynthesisError(f"every clip is shorter than two transition windows ({2 * k + 1} frames)")
    a, b, d = transition_distances(db, k, threshold, max(int(round(min_gap * db.fps)), 1))
    n = db.num_rows
    nxt = db.next_row
    natural = np.flatnonzero(nxt >= 0)
    src = np.concatenate([natural, a])
    dst = np.concatenate([nxt[natural], b + k])
    adjacency = csr_matrix((np.ones(len(src)), (src, dst)), shape=(n, n))
    count, labels = connected_components(adjacency, directed=True, connection="strong")
    sizes = np.bincount(labels, minlength=count)
    keep = labels == int(np.argmax(sizes))
    if keep.sum() < 2:
        raise SynthesisError(
            f"no transitions under {threshold:g} m join the clips into a graph a walk can stay in; "
            "raise the threshold or add clips"
        )
    inside = keep[a] & keep[b + k]
    order = np.lexsort((b[inside], a[inside]))
    return MotionGraph(db, k, float(threshold), a[inside][order], b[inside][order], d[inside][order], keep, len(a))


def along_path(points: np.ndarray, speed: float, fps: float) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """A :meth:`MotionGraph.follow` target: the point reached going along a polyline ``(P, 2)`` (metres)
    at ``speed`` m/s from its start, at each frame (``fps``); past its end, its last point.

    The path is followed in time: a walk matched by arc length alone (Kovar et al.'s error) is
    matched best by standing at the start, once a database has standing in it.
    """
    pts = np.asarray(points, dtype=np.float64)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])

    def target(t: np.ndarray, s: np.ndarray) -> np.ndarray:
        at = np.asarray(t, dtype=np.float64) * (speed / fps)
        return np.stack([np.interp(at, arc, pts[:, 0]), np.interp(at, arc, pts[:, 1])], axis=-1)

    return target


def path_length(points: np.ndarray) -> float:
    """The length of a polyline ``(P, 2)``."""
    return float(np.linalg.norm(np.diff(np.asarray(points, dtype=np.float64), axis=0), axis=1).sum())


def typical_speed(db: Database) -> float:
    """The median ground speed (m/s) of the database's rows that move faster than 0.3 m/s."""
    speed = np.linalg.norm(db.step, axis=1) * db.fps * db.metres_per_unit
    moving = speed[speed > 0.3]
    return float(np.median(moving)) if len(moving) else 1.0


def on_time(points: np.ndarray) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """A :meth:`MotionGraph.follow` target: frame ``t``'s point of a timed path ``(F, 2)`` (metres),
    wherever the walk has got to (the path says where and when)."""
    pts = np.asarray(points, dtype=np.float64)

    def target(t: np.ndarray, s: np.ndarray) -> np.ndarray:
        return pts[np.minimum(np.asarray(t), len(pts) - 1)]

    return target
