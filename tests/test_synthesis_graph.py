"""Motion graphs on LaFAN1's four minutes of walking and on the mocap-db: distances, pruning, walks, paths."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from kinema.synthesis import database, graph
from kinema.synthesis.errors import SynthesisError
from kinema.synthesis.features import ground_axes

from ._editing_support import ground_of
from ._synthesis_support import clip_reference, lafan_clip, mocap_database, speeds, world_positions


@cache
def lafan_graph() -> graph.MotionGraph:
    db = database.build_database([lafan_clip()], ["lafan1"], require_future=False)
    return graph.build_graph(db)


def _aligned(p: np.ndarray, q: np.ndarray, up: np.ndarray) -> float:
    """The RMS distance of point sets ``(n, 3)`` after the best turn of ``q`` about ``up`` and shift along the
    ground, found numerically (scipy), with the shift the one that matches their ground centroids."""
    forward, left = ground_axes_from(up)
    pc = np.stack([p @ forward, p @ left], 1)
    qc = np.stack([q @ forward, q @ left], 1)

    def cost(theta: float) -> float:
        c, s = np.cos(theta), np.sin(theta)
        turned = qc @ np.array([[c, s], [-s, c]])
        shift = pc.mean(0) - turned.mean(0)
        return float(((pc - turned - shift) ** 2).sum() + ((p @ up - q @ up) ** 2).sum())

    grid = np.linspace(-np.pi, np.pi, 73)
    start = grid[int(np.argmin([cost(t) for t in grid]))]
    best = minimize_scalar(cost, bounds=(start - 0.1, start + 0.1), method="bounded", options={"xatol": 1e-10})
    return float(np.sqrt(best.fun / len(p)))


def ground_axes_from(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    axis = int(np.argmax(np.abs(up)))
    forward = np.zeros(3)
    forward[(axis + 1) % 3] = 1.0
    return forward, np.cross(up, forward)


def test_window_distances_match_a_numerical_alignment(corpus):
    g = lafan_graph()
    db, k = g.db, g.window
    dist = graph.WindowDistances(db, k)
    q, t = db.world_transforms(db.quats, db.trans, db.place, db.heading)
    from kinema.kinematics import forward_kinematics

    pos = forward_kinematics(db.skeleton.parents, q, t).positions * db.metres_per_unit
    rng = np.random.default_rng(3)
    pairs = list(zip(g.sources[:5], g.targets[:5])) + [tuple(rng.integers(0, dist.starts, 2)) for _ in range(5)]
    for a, b in pairs:
        want = _aligned(pos[a : a + k].reshape(-1, 3), pos[b : b + k].reshape(-1, 3), db.up.vector)
        got = dist.block(int(a), int(a) + 1)[0, int(b)]
        assert got == pytest.approx(want, abs=1e-6), (a, b)


def test_graph_keeps_local_minima_under_the_threshold_in_one_strong_component(corpus):
    g = lafan_graph()
    db, k = g.db, g.window
    assert 100 < g.num_transitions <= g.candidates
    assert (g.costs <= g.threshold).all()
    # every kept transition stays in its clip's windows and lands on a kept row with somewhere to go
    assert (g.sources + k <= db.starts[db.clip_of[g.sources] + 1]).all()
    assert g.keep[g.sources].all() and g.keep[g.targets + k].all()
    # from every kept row a walk can go on: it has a kept next row or a transition
    for row in np.flatnonzero(g.keep):
        assert g.choices(row), row
    assert g.keep.mean() > 0.9  # almost every frame of four minutes of walking is reachable


def test_ten_minute_random_walk_has_no_dead_end_and_no_root_jump(corpus):
    g = lafan_graph()
    db = g.db
    frames = int(600 * db.fps)
    walk = g.random_walk(frames, seed=4)
    rows = g.rows(walk)
    assert len(rows) == frames and len(walk.transitions) > 50
    motion = g.motion(walk)
    assert motion.num_frames == frames and motion.skeleton == db.skeleton
    pos = world_positions(motion) * 0.01  # LaFAN1 is in centimetres
    body = pos[:, motion.skeleton.index("Hips")]
    assert np.linalg.norm(body[2:] - 2 * body[1:-1] + body[:-2], axis=-1).max() < 0.05
    assert (speeds(pos, motion.fps).max(0) / clip_reference("lafan1")["peak"]).max() < 1.5
    again = g.motion(g.random_walk(frames, seed=4))
    assert np.array_equal(again.values, motion.values)  # seeded: the same walk every run


def test_path_following_stays_near_the_path(corpus):
    g = lafan_graph()
    db = g.db
    u = np.linspace(0, 1, 200)
    path = np.stack([20 * u, 3 * np.sin(2 * np.pi * u)], 1)  # an S, forward/left metres
    speed = graph.typical_speed(db)
    frames = int(np.ceil(graph.path_length(path) / speed * db.fps))
    walk = g.follow(graph.along_path(path, speed, db.fps), frames, place=np.zeros(2))
    motion = g.motion(walk, place=np.zeros(3))
    body = world_positions(motion)[:, motion.skeleton.index("Hips")] * 0.01  # metres
    root = body[:, [2, 0]]  # Y up: forward is +Z, left +X
    gap = np.sqrt(((root[:, None] - path[None]) ** 2).sum(-1)).min(1)
    assert np.median(gap) < 0.5 and gap.max() < 1.5, (np.median(gap), gap.max())
    assert np.linalg.norm(root[-1] - path[-1]) < 2.0  # it gets to the end
    # the search sees exactly the body path the assembled walk takes
    from kinema.editing.root import body_transform

    forward, left = ground_axes(db.up)
    _, body = body_transform(motion, motion.local_quaternions(), motion.local_translations())
    body = ground_of(body, db.up.vector) * db.metres_per_unit
    seen = g.body_ground_path(walk, np.zeros(2))
    assert np.abs(np.stack([body @ forward, body @ left], 1) - seen).max() < 1e-6


def test_graph_saves_and_loads(mocap_db, tmp_path):
    g = graph.build_graph(mocap_database())
    path = tmp_path / "g.npz"
    graph.write_graph(g, path)
    back = graph.read_graph(path)
    assert np.array_equal(back.sources, g.sources) and np.array_equal(back.keep, g.keep)
    assert back.window == g.window and back.db.skeleton == g.db.skeleton
    walk = g.random_walk(200, seed=1)
    assert np.array_equal(back.motion(back.random_walk(200, seed=1)).values, g.motion(walk).values)
    database.write_database(mocap_database(), tmp_path / "db.npz")  # a matching database is no graph
    with pytest.raises(SynthesisError, match="not a kinema motion graph"):
        graph.read_graph(tmp_path / "db.npz")


def test_a_threshold_too_small_for_any_walk_is_one_error(mocap_db):
    with pytest.raises(SynthesisError, match="raise the threshold"):
        graph.build_graph(mocap_database(), threshold=1e-6)
