"""Blending: weighted mixes of motions of one skeleton, transitions and concatenation.

Motions are put on one timeline *by time*, not by frame count, so clips of any
frame rate mix: each input is sampled at the output's frame times (optionally
after aligning them by duration or by dynamic time warping). Rotations mix by
incremental quaternion slerp or by normalized weighted quaternion averaging;
translations by weighted averaging. A transition and a concatenation with a
blend window are the same operation: a cross-fade over an overlap.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..body.ground import yaw_quat
from ..errors import EditError
from ..figure import UpAxis
from ..motion import Motion
from ..rotations import quat_normalize, quat_rotate, slerp
from .root import body_frame, move_roots, up_vector
from .sampling import by_blocks, decode, decode_as, encode, frame_positions, interpolate, require_frames
from .timing import SLOPE_LIMIT, dtw_align

BLEND_METHODS = ("slerp", "average")
ALIGN_METHODS = ("none", "duration", "dtw")


def mix(
    quats: np.ndarray, trans: np.ndarray, weights: np.ndarray, method: str = "slerp"
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mix of ``K`` pose sequences: quaternions ``(K, F, J, 4)``, translations ``(K, F, J, 3)``.

    ``weights`` are ``(K, F)``.

    ``"slerp"``: incremental slerp, ``q = slerp(q, q_k, w_k / (w_0 + ... + w_k))``
    (exact for two inputs, order-dependent for more). ``"average"``: the weighted
    sum of quaternions flipped onto the first one's hemisphere, normalized.
    Weights are normalized to sum 1 per frame.
    """
    if method not in BLEND_METHODS:
        raise EditError(f"blend method must be one of {BLEND_METHODS}, got {method!r}")
    w = np.asarray(weights, dtype=np.float64)
    total = w.sum(axis=0)
    if np.any(w < 0) or np.any(total <= 0):
        raise EditError("blend weights must be non-negative with a positive sum on every frame")
    w = w / total
    t = np.einsum("kf,kfjc->fjc", w, trans)
    if method == "slerp":
        q, acc = quats[0], w[0]
        for k in range(1, len(quats)):  # a loop over inputs, not frames
            acc = acc + w[k]
            frac = np.divide(w[k], acc, out=np.zeros_like(acc), where=acc > 0)
            q = by_blocks(lambda p, r, f: slerp(p, r, np.broadcast_to(f[:, None], p.shape[:2])), q, quats[k], frac)
        return q, t
    sign = np.where(np.sum(quats * quats[:1], axis=-1, keepdims=True) < 0, -1.0, 1.0)
    return quat_normalize(np.einsum("kf,kfjc->fjc", w, quats * sign)), t


def _source_times(ref: Motion, other: Motion, align: str, times: np.ndarray, slope_limit: float) -> np.ndarray:
    if align == "none" or other is ref:
        return times
    if align == "duration":
        span_ref = max((ref.num_frames - 1) * ref.frame_time, 1e-12)
        return times * ((other.num_frames - 1) * other.frame_time / span_ref)
    return dtw_align(ref, other, slope_limit=slope_limit).source_times


def blend(
    motions: Sequence[Motion],
    weights: Sequence[float] | np.ndarray | None = None,
    *,
    method: str = "slerp",
    align: str = "none",
    align_root: bool = False,
    translation: str = "linear",
    up: UpAxis | str | None = None,
    slope_limit: float = SLOPE_LIMIT,
) -> Motion:
    """Weighted blend of two or more motions of one skeleton, at the first motion's frame rate.

    One skeleton means the same joint names and hierarchy (joint order, rotation
    orders and OFFSETs may differ); the result has the first motion's skeleton.

    ``weights`` are one per motion, or ``(K, F)`` per output frame (default equal).
    ``align``: ``"none"`` mixes postures at equal times (the output ends with the
    shortest clip); ``"duration"`` stretches every clip to the first one's length;
    ``"dtw"`` warps every clip onto the first by dynamic time warping (a smooth,
    strictly increasing warp that plays a clip at most ``slope_limit`` times faster
    or slower, see :func:`~kinema.editing.dtw_align`).

    The clips are mixed in the body's ground frame (see :func:`mix_on_ground`): each
    frame's posture is moved on the ground so the body stands over the origin facing
    heading 0, those postures are mixed, and the body's path is rebuilt from the
    mixed steps and turns, so clips walking in different directions or places do
    not average into a slide. The path starts at the weighted mix of the clips'
    first positions and headings, or with ``align_root`` where and as the first
    clip starts.
    """
    motions = list(motions)
    if len(motions) < 2:
        raise EditError("blend needs two or more motions")
    if align not in ALIGN_METHODS:
        raise EditError(f"align must be one of {ALIGN_METHODS}, got {align!r}")
    require_frames(*motions, what="blend")
    ref = motions[0]
    span = (ref.num_frames - 1) * ref.frame_time
    if align == "none":
        span = min(span, *((m.num_frames - 1) * m.frame_time for m in motions[1:]))
    n = int(np.floor(span / ref.frame_time + 1e-6)) + 1
    times = np.arange(n) * ref.frame_time
    w = np.ones(len(motions)) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.ndim == 1:
        if len(w) != len(motions):
            raise EditError(f"expected {len(motions)} weights, got {len(w)}")
        w = np.repeat(w[:, None], n, axis=1)
    elif w.shape != (len(motions), n):
        raise EditError(f"per-frame weights must be ({len(motions)}, {n}), got {w.shape}")
    qs, ts = [], []
    for m in motions:  # a loop over inputs, not frames
        q, t = decode_as(ref, m)
        q, t = interpolate(q, t, frame_positions(m, _source_times(ref, m, align, times, slope_limit)), translation)
        qs.append(q)
        ts.append(t)
    q, t, _, _ = mix_on_ground(ref, np.stack(qs), np.stack(ts), w, method, start=0 if align_root else None, up=up)
    return encode(ref, q, t)


def mix_on_ground(
    ref: Motion,
    quats: np.ndarray,
    trans: np.ndarray,
    weights: np.ndarray,
    method: str = "slerp",
    *,
    start: int | None = None,
    up: UpAxis | str | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`mix` of ``K`` pose sequences ``(K, F, J, ...)`` (in ``ref``'s joint order) in the body's ground frame,
    and the path it put them on: the body's ground points ``(F, 3)`` and headings ``(F,)``.

    Every frame of every input is turned about the up axis and moved on the ground
    so its body joint stands over the origin with heading 0 (the alignment of
    registration curves, Kovar and Gleicher 2003); those postures are mixed. Each
    input's step on the ground from one frame to the next, seen from its own body
    frame, and its turn are mixed with the weights too, and the mixed steps and
    turns are summed into the result's path. It starts at input ``start``'s first
    position and heading, or (``None``) at the weighted mix of all inputs' (headings
    mixed as angles from the first input's, within half a turn). One input of weight
    1 comes back as it was (to rounding).
    """
    u = up_vector(ref, up)
    roots = ref.skeleton.roots
    k, frames = quats.shape[:2]
    ground_pos, head = np.empty((k, frames, 3)), np.empty((k, frames))
    local_q, local_t = np.empty_like(quats), np.empty_like(trans)
    for i in range(k):  # a loop over inputs, not frames
        ground_pos[i], head[i] = body_frame(ref, quats[i], trans[i], up)
        local_q[i], local_t[i] = move_roots(quats[i], trans[i], roots, -head[i], ground_pos[i], -ground_pos[i], u)
    q, t = mix(local_q, local_t, weights, method)  # checks the weights
    w = np.asarray(weights, dtype=np.float64)
    w = w / w.sum(axis=0)
    # each input's steps and turns, seen from its own body frame, mixed with the weights between the frames
    steps = quat_rotate(yaw_quat(-head[:, :-1], u), np.diff(ground_pos, axis=1))
    turns = np.diff(head, axis=1)
    between = 0.5 * (w[:, 1:] + w[:, :-1])
    if start is None:
        first_head = head[0, 0] + w[:, 0] @ (np.angle(np.exp(1j * (head[:, 0] - head[0, 0]))))
        first_pos = w[:, 0] @ ground_pos[:, 0]
    else:
        first_head, first_pos = head[start, 0], ground_pos[start, 0]
    path_head = first_head + np.concatenate([[0.0], np.cumsum(np.einsum("kf,kf->f", between, turns))])
    step = quat_rotate(yaw_quat(path_head[:-1], u), np.einsum("kf,kfc->fc", between, steps))
    path_pos = first_pos + np.concatenate([np.zeros((1, 3)), np.cumsum(step, axis=0)])
    return (*move_roots(q, t, roots, path_head, np.zeros(3), path_pos, u), path_pos, path_head)


def smoothstep(x: np.ndarray) -> np.ndarray:
    """The C1 ease ``3x^2 - 2x^3`` on ``[0, 1]``."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def transition(
    a: Motion,
    b: Motion,
    frames: int = 0,
    *,
    align_root: bool = True,
    method: str = "slerp",
    up: UpAxis | str | None = None,
) -> Motion:
    """``a`` followed by ``b``, cross-faded over ``frames`` overlapping frames, at ``a``'s frame rate.

    With ``align_root`` the root continues where ``a`` leaves it: with a blend
    window, the window's postures are mixed in the body's ground frame and its path
    is built from the mixed steps and turns of both clips, starting on ``a``'s path
    (see :func:`mix_on_ground`), and the rest of ``b`` is turned about the up axis
    and moved on the ground to go on from the window's last frame; without one,
    ``b``'s first frame lands one frame of ``a``'s own last step (travel and turn)
    beyond ``a``'s last frame. Either way the root never moves faster than in the
    clips. Without ``align_root`` the clips are mixed where they are. The result
    has ``len(a) + len(b) - frames`` frames.
    """
    require_frames(a, b, what="transition")
    if not 0 <= frames <= min(a.num_frames, b.num_frames):
        raise EditError(f"the blend window must be 0 to {min(a.num_frames, b.num_frames)} frames, got {frames}")
    qa, ta = decode(a)
    qb, tb = decode_as(a, b)
    if not np.isclose(a.frame_time, b.frame_time):
        span = (b.num_frames - 1) * b.frame_time
        u = frame_positions(b, np.arange(int(np.floor(span / a.frame_time + 1e-6)) + 1) * a.frame_time)
        qb, tb = interpolate(qb, tb, u, "linear")
        frames = min(frames, len(qb))
    k = len(qa) - frames
    w = smoothstep(np.arange(1, frames + 1) / (frames + 1))
    window = np.stack([qa[k:], qb[:frames]]), np.stack([ta[k:], tb[:frames]]), np.stack([1 - w, w])
    if align_root and frames:
        qm, tm, path_pos, path_head = mix_on_ground(a, *window, method, start=0, up=up)
        # the rest of b goes on from the window's path where it ends, as b went on from its own frame there
        qb, tb = _move_to(a, qb, tb, frames - 1, path_pos[-1], path_head[-1], up)
    else:
        if align_root:  # continue by one frame of a's own last step, turned with a's last heading change
            u = up_vector(a, up)
            ga, ha = body_frame(a, qa[-2:], ta[-2:], up) if len(qa) > 1 else body_frame(a, qa, ta, up)
            step, turn = ga[-1] - ga[0], ha[-1] - ha[0]
            gb, hb = (x[0] for x in body_frame(a, qb[:1], tb[:1], up))
            target_h, target_g = ha[-1] + turn, ga[-1] + quat_rotate(yaw_quat(turn, u), step)
            qb, tb = move_roots(qb, tb, a.skeleton.roots, target_h - hb, gb, target_g - gb, u)
            window = np.stack([qa[k:], qb[:frames]]), np.stack([ta[k:], tb[:frames]]), window[2]
        qm, tm = mix(*window, method)
    q = np.concatenate([qa[:k], qm, qb[frames:]])
    t = np.concatenate([ta[:k], tm, tb[frames:]])
    return encode(a, q, t)


def _move_to(
    ref: Motion, q: np.ndarray, t: np.ndarray, at: int, place: np.ndarray, heading: float, up: UpAxis | str | None
) -> tuple[np.ndarray, np.ndarray]:
    """Transforms ``q, t`` moved rigidly on the ground so frame ``at``'s body stands at ground point
    ``place`` with ``heading`` (all in ``ref``'s joint order)."""
    g, h = body_frame(ref, q[at : at + 1], t[at : at + 1], up)
    return move_roots(q, t, ref.skeleton.roots, heading - h[0], g[0], place - g[0], up_vector(ref, up))


def concatenate(motions: Sequence[Motion], *, blend: int = 0, align_root: bool = True) -> Motion:
    """Clips one after another, each continuing the previous one's root position and heading.

    ``blend`` > 0 cross-fades ``blend`` frames at every seam (see :func:`transition`).
    """
    motions = list(motions)
    if not motions:
        raise EditError("concatenate needs at least one motion")
    out = motions[0]
    for m in motions[1:]:  # a loop over clips, not frames
        out = transition(out, m, blend, align_root=align_root)
    return out
