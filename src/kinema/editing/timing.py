"""Timing edits: slicing, resampling, time warping and dynamic time warping.

Resampling and time warping are both "sample the motion at other times"
(:func:`kinema.editing.sampling.sample`): a time map gives, for every output
frame, the source time to take the posture from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.ground import yaw_quat
from ..errors import EditError
from ..figure import UpAxis, figure_height, up_axis
from ..motion import Motion, frozen
from ..rotations import quat_rotate
from .root import body_frame
from .sampling import frame_positions, joint_order, require_frames, sample


def slice_frames(motion: Motion, start: int | None = None, stop: int | None = None, step: int = 1) -> Motion:
    """Frames ``start:stop:step`` (Python slice rules); a step > 1 also lengthens the frame time."""
    if step < 1:
        raise EditError("step must be a positive integer")
    out = motion[start:stop:step]
    return out.replace(values=frozen(out.values.copy()), frame_time=motion.frame_time * step)  # its own rows


def slice_time(motion: Motion, start: float = 0.0, stop: float | None = None) -> Motion:
    """The frames whose times fall in ``[start, stop)`` seconds (``stop=None``: to the end)."""
    times = motion.times
    eps = 1e-9 * motion.frame_time
    keep = times >= start - eps
    if stop is not None:
        keep &= times < stop - eps
    idx = np.flatnonzero(keep)
    return motion.replace(values=frozen(motion.values[idx]))


def resample(motion: Motion, fps: float, *, translation: str = "linear") -> Motion:
    """The motion at another frame rate, covering the same time span (first to last frame).

    Rotations are slerped, translations interpolated ``"linear"`` or ``"cubic"``.
    """
    if not fps > 0:
        raise EditError(f"fps must be positive, got {fps}")
    span = (motion.num_frames - 1) * motion.frame_time
    n = int(np.floor(span * fps + 1e-6)) + 1
    return sample(motion, np.arange(n) / fps, frame_time=1.0 / fps, translation=translation)


def time_map_from_speed(motion: Motion, speed: np.ndarray | float, fps: float | None = None) -> np.ndarray:
    """Source times for output frames, for a playback ``speed`` per source frame (2 = twice as fast).

    Output time advances by ``frame_time / speed`` per source frame; the result is
    the source time of each output frame at ``fps`` (default the input's).
    """
    speed = np.broadcast_to(np.asarray(speed, dtype=np.float64), (motion.num_frames,))
    if np.any(~(speed > 0)):
        raise EditError("speed must be positive everywhere")
    src = motion.times
    # trapezoidal integral of dt_out = dt_src / speed
    inv = 1.0 / speed
    out = np.concatenate([[0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * motion.frame_time)])
    step = 1.0 / (fps or motion.fps)
    n = int(np.floor(out[-1] / step + 1e-6)) + 1
    return np.interp(np.arange(n) * step, out, src)


def time_map_from_keys(keys: np.ndarray, fps: float, *, smooth: bool = True) -> np.ndarray:
    """Source times for output frames from key pairs ``(source_time, output_time)``.

    Both columns must increase strictly. The output spans the key output times
    from first to last; between keys the map is monotone cubic (PCHIP) or linear.
    """
    keys = np.asarray(keys, dtype=np.float64).reshape(-1, 2)
    if len(keys) < 2 or np.any(np.diff(keys, axis=0) <= 0):
        raise EditError("time keys need two or more (source, output) pairs, both increasing")
    src, dst = keys[:, 0], keys[:, 1]
    n = int(np.floor((dst[-1] - dst[0]) * fps + 1e-6)) + 1
    out_times = dst[0] + np.arange(n) / fps
    if smooth and len(keys) > 2:
        from scipy.interpolate import PchipInterpolator  # imported when used (slow to import)

        return PchipInterpolator(dst, src)(out_times)
    return np.interp(out_times, dst, src)


def time_warp(
    motion: Motion,
    *,
    speed: np.ndarray | float | None = None,
    keys: np.ndarray | None = None,
    source_times: np.ndarray | None = None,
    fps: float | None = None,
    translation: str = "linear",
) -> Motion:
    """Apply a monotone time map: a ``speed`` curve, key ``(source, output)`` time pairs, or ``source_times``.

    ``source_times`` gives, for each output frame, the source time to sample.
    The output has ``fps`` (default the input's).
    """
    require_frames(motion, what="time_warp")
    given = [x is not None for x in (speed, keys, source_times)]
    if sum(given) != 1:
        raise EditError("give exactly one of speed, keys, source_times")
    fps = fps or motion.fps
    if speed is not None:
        source_times = time_map_from_speed(motion, speed, fps)
    elif keys is not None:
        source_times = time_map_from_keys(keys, fps)
    source_times = np.asarray(source_times, dtype=np.float64)
    if np.any(np.diff(source_times) < 0):
        raise EditError("a time map must not run backwards")
    return sample(motion, source_times, frame_time=1.0 / fps, translation=translation)


def pose_features(motion: Motion, *, up: UpAxis | str | None = None) -> np.ndarray:
    """Pose features for alignment ``(F, 3J)``: joint positions in the body's ground frame, per height.

    Positions are taken relative to the body joint's ground point and turned by
    minus its heading (see :mod:`kinema.editing.root`), so a clip matches a copy of
    itself walked elsewhere or in another direction; lengths are divided by the
    figure's height.
    """
    up = up_axis(motion, up)
    u = up.vector
    pos = motion.world().positions
    place, heading = body_frame(motion, motion.local_quaternions(), motion.local_translations(), up)
    rel = quat_rotate(yaw_quat(-heading, u)[:, None], pos - place[:, None])
    height = figure_height(motion, up) or 1.0
    return rel.reshape(len(rel), -1) / height


MAX_DTW_CELLS = 40_000_000  # frame pairs (about 400 MB: the cost table and the path's back-pointers)


@dataclass(frozen=True)
class Alignment:
    """Result of :func:`dtw_align`: the warping path, the time map and ``b`` aligned to ``a``."""

    path: np.ndarray  # (K, 2) matched frame pairs (i in a, j in b sampled at a's frame rate), both non-decreasing
    path_times: np.ndarray  # (K, 2) the same pairs in seconds (time in a, time in b)
    source_times: np.ndarray  # (Fa,) time in b matched to each frame of a, seconds
    aligned: Motion  # b sampled at source_times, on a's frame rate
    cost: float  # total cost of the path

    @property
    def slopes(self) -> tuple[float, float]:
        """The warp's smallest and largest slope between output frames: how much slower and faster ``b`` plays."""
        if len(self.source_times) < 2:
            return 1.0, 1.0
        slope = np.diff(self.source_times) / self.aligned.frame_time
        return float(slope.min()), float(slope.max())


def _check_size(n: int, m: int) -> None:
    if n * m > MAX_DTW_CELLS:
        raise EditError(
            f"dynamic time warping of {n} x {m} frames needs too much memory; "
            "slice or resample the clips first (e.g. to 30 fps)"
        )


def slope_steps(slope_limit: float) -> tuple[int, int]:
    """Sakoe and Chiba's slope constraint ``P = n / m`` for a slope limit: ``(m, n)``, ``n <= 4``.

    At most ``m`` steps in a row along one clip, then ``n`` diagonal steps: the path's
    slope stays within ``[1 / (1 + m / n), 1 + m / n]``, the largest such range within
    ``[1 / slope_limit, slope_limit]``.
    """
    if not (1.25 <= slope_limit < np.inf):
        raise EditError(f"the slope limit must be a number of at least 1.25, got {slope_limit}")
    return max(((int(np.floor((slope_limit - 1.0) * n + 1e-9)), n) for n in range(1, 5)), key=lambda r: r[0] / r[1])


def dtw_path(cost: np.ndarray, steps: tuple[int, int] = (1, 1)) -> tuple[np.ndarray, float]:
    """Minimum-cost monotone path through a cost matrix ``(n, m)`` from ``(0, 0)`` to ``(n - 1, m - 1)``.

    Steps are (1, 0), (0, 1) and (1, 1); the cost of a path is the sum of its cells.
    ``steps = (M, N)`` adds Sakoe and Chiba's (1978) slope constraint ``P = N / M``: a
    run of steps along one axis is at most ``M`` long, and after a run the path goes
    ``N`` steps diagonally before it steps along either axis again (their step patterns;
    the path starts free); the default ``(1, 1)`` keeps slopes within [1/2, 2]. The dynamic programme's states are
    the cell and how the path came in (``D_1 .. D_N``: ``k`` diagonal steps since a run,
    ``D_N`` free; ``A_1 .. A_M``, ``B_1 .. B_M``: ``k`` steps along one axis); it sweeps
    anti-diagonals ``i + j = k``, whose cells depend only on the two before, each sweep
    step a few vectorized NumPy operations (``n + m`` steps). Backtracking follows
    stored choices (a loop over the path's at most ``n + m`` cells). Raises
    :class:`~kinema.errors.EditError` when no path keeps to the constraint.
    """
    n, m = cost.shape
    _check_size(n, m)
    runs, diagonals = steps
    acc, came_diag, came_free = _dtw_sweep(np.asarray(cost, dtype=np.float64), runs, diagonals)
    total = float(acc.min())
    if not np.isfinite(total):
        raise EditError(f"no warp of {n} frames onto {m} keeps within the slope limit of {1 + runs / diagonals:g}")
    return _dtw_backtrack(came_diag, came_free, int(np.argmin(acc)), runs, diagonals), total


def _dtw_sweep(cost: np.ndarray, runs: int, diagonals: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The DP of :func:`dtw_path`: the last cell's cost per state, and every cell's stored choices.

    States ``0 .. N-1`` are ``D_1 .. D_N``, then ``A_1 .. A_M`` (steps in ``j``), then
    ``B_1 .. B_M`` (steps in ``i``). ``came_diag[i, j]``: the state ``D_1`` came from;
    ``came_free[i, j]``: ``D_N`` came from ``D_N`` (not ``D_{N-1}``).
    """
    n, m = cost.shape
    free, a0, b0 = diagonals - 1, diagonals, diagonals + runs
    states = diagonals + 2 * runs
    came_diag = np.zeros((n, m), np.int8 if states < 128 else np.int16)
    came_free = np.zeros((n, m), bool)
    # accumulated costs on the last two anti-diagonals, by state and by i + 1 (index 0: i = -1, never reached)
    prev2, prev1 = np.full((states, n + 1), np.inf), np.full((states, n + 1), np.inf)
    prev1[free, 1] = cost[0, 0]
    ends_run = np.r_[a0:states] if diagonals > 1 else np.r_[free, a0:states]
    for k in range(1, n + m - 1):
        i = np.arange(max(0, k - m + 1), min(n - 1, k) + 1)
        along_j, along_i, diag = prev1[:, i + 1], prev1[:, i], prev2[:, i]  # from (i, j-1), (i-1, j), (i-1, j-1)
        new = np.empty((states, len(i)))
        new[a0], new[a0 + 1 : b0] = along_j[free], along_j[a0 : b0 - 1]
        new[b0], new[b0 + 1 :] = along_i[free], along_i[b0 : states - 1]
        options = diag[ends_run]
        best = np.argmin(options, axis=0)
        new[0] = options[best, np.arange(len(i))]
        came_diag[i, k - i] = ends_run[best]
        if diagonals > 1:
            new[1:free] = diag[: free - 1]
            stay = diag[free] < diag[free - 1]
            new[free] = np.where(stay, diag[free], diag[free - 1])
            came_free[i, k - i] = stay
        new += cost[i, k - i]
        prev2, prev1 = prev1, np.full((states, n + 1), np.inf)
        prev1[:, i + 1] = new
    return prev1[:, n], came_diag, came_free


def _dtw_backtrack(came_diag: np.ndarray, came_free: np.ndarray, state: int, runs: int, diagonals: int) -> np.ndarray:
    """The path of :func:`_dtw_sweep`'s choices back from the last cell in ``state`` (a loop over path cells)."""
    free, a0, b0 = diagonals - 1, diagonals, diagonals + runs
    i, j = came_diag.shape[0] - 1, came_diag.shape[1] - 1
    path = [(i, j)]
    while i or j:
        if state >= b0:  # B_k: a step in i
            i, state = i - 1, (free if state == b0 else state - 1)
        elif state >= a0:  # A_k: a step in j
            j, state = j - 1, (free if state == a0 else state - 1)
        else:  # D_k: a diagonal step
            if state == 0:
                state = int(came_diag[i, j])
            elif state == free and came_free[i, j]:
                pass
            else:
                state -= 1
            i, j = i - 1, j - 1
        path.append((i, j))
    return np.array(path[::-1], dtype=np.int64)


SLOPE_LIMIT = 2.0  # a DTW time warp's slope stays within [1 / SLOPE_LIMIT, SLOPE_LIMIT]
KNOT_SPACING = 0.1  # seconds of the reference between the knots of a DTW time warp's spline
SMOOTHING = 10.0  # weight of the slope's changes against the fit to the path (see fit_time_warp)
MAX_KNOT_INTERVALS = 400  # longer clips get wider knot spacing (the fit's cost grows as the cube of this)


def fit_time_warp(
    x: np.ndarray,
    y: np.ndarray,
    span_x: float,
    span_y: float,
    times: np.ndarray,
    *,
    slope_limit: float = SLOPE_LIMIT,
    knot_spacing: float = KNOT_SPACING,
    smoothing: float = SMOOTHING,
) -> np.ndarray:
    """A smooth, strictly increasing time map fit to matched times ``(x, y)``, evaluated at ``times``.

    The map ``f`` is a cubic B-spline on ``[0, span_x]`` with uniform knots about
    ``knot_spacing`` apart (at most ``MAX_KNOT_INTERVALS`` intervals), its ends pinned:
    ``f(0) = 0``, ``f(span_x) = span_y``. Its slope, a quadratic B-spline, has its
    coefficients ``d`` bounded to ``[1 / slope_limit, slope_limit]`` (widened to
    include the mean slope ``span_y / span_x`` when that lies outside, which leaves
    only the uniform stretch); a B-spline lies within the range of its coefficients,
    so the slope does too, everywhere, and ``f`` increases strictly. The
    coefficients minimize ``sum (f(x) - y)^2 + smoothing * P / M * sum (h * diff(d))^2``
    (``P`` points, ``M`` coefficients, ``h`` the knot interval): a bounded
    least-squares fit, as registration curves (Kovar and Gleicher 2003) fit theirs.
    ``x`` and ``y`` are seconds (a DTW path's frame pairs times the frame times).
    """
    times = np.asarray(times, dtype=np.float64)
    if span_x <= 0 or span_y <= 0:  # a single frame on either side: nothing to warp
        return np.zeros_like(times)
    ratio = span_y / span_x
    lo, hi = min(1.0 / slope_limit, ratio), max(slope_limit, ratio)
    if min(ratio - lo, hi - ratio) < 1e-9 * ratio:  # the bounds leave one map: the uniform stretch
        return np.clip(times, 0.0, span_x) * ratio

    from scipy.interpolate import BSpline  # imported when used (slow to import)

    intervals = int(min(max(np.ceil(span_x / knot_spacing), 1), MAX_KNOT_INTERVALS))
    knots = np.concatenate([[0.0] * 3, np.linspace(0.0, span_x, intervals + 1), [span_x] * 3])
    n = len(knots) - 4  # spline coefficients c; c[0] = f(0) = 0
    # slope coefficients d[k] = (c[k+1] - c[k]) / w[k]; the slope's basis functions integrate to w
    w = (knots[4 : n + 3] - knots[1:n]) / 3.0
    m = n - 1
    cumulative = np.tril(np.ones((m, m))) * w  # c[1:] = cumulative @ d
    basis = BSpline.design_matrix(np.clip(x, 0.0, span_x), knots, 3)[:, 1:]  # sparse, 4 per row
    # normal equations of the data rows f(x) - y and the smoothing rows (changes of slope over a knot interval)
    diff = (np.eye(m, k=1) - np.eye(m))[:-1] * (span_x / intervals * np.sqrt(smoothing * len(x) / m))
    gram = cumulative.T @ (basis.T @ basis).toarray() @ cumulative + diff.T @ diff
    rhs = cumulative.T @ (basis.T @ np.asarray(y, dtype=np.float64))
    d = bounded_quadratic(gram, rhs, w, span_y, lo, hi)
    c = np.concatenate([[0.0], np.cumsum(d * w)])
    return BSpline(knots, c, 3)(np.clip(times, 0.0, span_x))


def bounded_quadratic(
    gram: np.ndarray, rhs: np.ndarray, w: np.ndarray, total: float, lo: float, hi: float, *, max_iter: int = 50
) -> np.ndarray:
    """The minimizer of ``d' gram d / 2 - rhs' d`` with ``lo <= d <= hi`` and ``w' d = total`` (``w > 0``).

    Primal-dual active sets (Hintermueller, Ito and Kunisch 2002): guess which bounds
    hold from the last iterate, solve the equality-constrained problem on the other
    variables, and repeat until the guess repeats, usually after a few solves (a loop
    over solver iterations). Should it not settle, scipy's sequential quadratic programming (
    SLSQP, the sum an exact equality constraint) takes over. Either way the result is then put
    within the bounds and onto the sum exactly, spreading the last residual over
    the room each variable has to its bound.
    """
    m = len(rhs)
    scale = 1.0 / np.diag(gram)
    d, r = np.full(m, total / w.sum()), np.zeros(m)  # the first guess: no bound holds
    guess, settled = None, False
    for _ in range(max_iter):
        z = d - scale * r
        at_lo, at_hi = z <= lo, z >= hi
        if guess is not None and np.array_equal(at_lo, guess[0]) and np.array_equal(at_hi, guess[1]):
            settled = True
            break
        guess = at_lo, at_hi
        free = np.flatnonzero(~(at_lo | at_hi))
        fixed = np.flatnonzero(at_lo | at_hi)
        d = np.where(at_lo, lo, hi)
        kkt = np.zeros((len(free) + 1, len(free) + 1))
        kkt[:-1, :-1] = gram[np.ix_(free, free)]
        kkt[:-1, -1] = kkt[-1, :-1] = w[free]
        b = np.concatenate([rhs[free] - gram[np.ix_(free, fixed)] @ d[fixed], [total - w[fixed] @ d[fixed]]])
        try:
            sol = np.linalg.solve(kkt, b)
        except np.linalg.LinAlgError:  # every variable at a bound: no freedom left for the sum
            break
        d[free] = sol[:-1]
        r = gram @ d - rhs + sol[-1] * w  # gradient of the Lagrangian; zero on the free variables
        r[free] = 0.0
    if not settled:
        from scipy.optimize import minimize

        # the bounds as inequality constraints: SLSQP's bounds= makes scipy 1.11 warn whenever a step leaves them
        both = np.vstack([np.eye(m), -np.eye(m)])
        fit = minimize(
            lambda x: 0.5 * x @ gram @ x - rhs @ x,
            np.clip(d, lo, hi),
            jac=lambda x: gram @ x - rhs,
            method="SLSQP",
            constraints=[
                {"type": "eq", "fun": lambda x: w @ x - total, "jac": lambda x: w},
                {"type": "ineq", "fun": lambda x: np.concatenate([x - lo, hi - x]), "jac": lambda x: both},
            ],
            options={"ftol": 1e-15, "maxiter": 1000},
        )
        d = fit.x
    d = np.clip(d, lo, hi)
    miss = total - w @ d
    room = (hi - d) if miss > 0 else (d - lo)
    return d + miss / max(w @ room, 1e-300) * room


def dtw_align(
    a: Motion,
    b: Motion,
    *,
    translation: str = "linear",
    features: str = "positions",
    slope_limit: float = SLOPE_LIMIT,
) -> Alignment:
    """Align ``b`` to ``a`` by dynamic time warping on pose features; returns the warp and the aligned motion.

    Features are joint positions in the body's ground frame (see
    :func:`pose_features`), with ``features="positions+velocities"`` adding their
    per-second velocities. ``b``'s features are sampled at ``a``'s frame rate first,
    so frames are matched by time and the slope of the DTW path is a speed-up. The
    path keeps to Sakoe and Chiba's slope constraint for ``slope_limit`` (see
    :func:`slope_steps`, :func:`dtw_path`); the time map is a smooth, strictly
    increasing spline fit to it (:func:`fit_time_warp`) whose slope, the speed-up of
    ``b``, stays within ``[1 / slope_limit, slope_limit]`` (registration curves, Kovar
    and Gleicher 2003), with both clips' first and last frames matched. Clips whose
    lengths differ by more than that are refused. The aligned motion has ``a``'s
    frames and rate; :attr:`Alignment.slopes` is the slope range used.
    """
    require_frames(a, b, what="dtw_align")
    perm = joint_order(a, b)
    if features not in ("positions", "positions+velocities"):
        raise EditError("features must be 'positions' or 'positions+velocities'")
    steps = slope_steps(slope_limit)
    span_a, span_b = (a.num_frames - 1) * a.frame_time, (b.num_frames - 1) * b.frame_time
    frames_b = int(round(span_b / a.frame_time)) + 1  # b's span on a's frame rate
    step_b = span_b / max(frames_b - 1, 1)
    _check_size(a.num_frames, frames_b)
    if span_a > 0 and span_b > 0 and not 1 / slope_limit <= span_b / span_a <= slope_limit:
        raise EditError(
            f"the clips last {span_a:.3g} s and {span_b:.3g} s: matching their ends needs a speed-up of "
            f"{span_b / span_a:.3g}, beyond the slope limit of {slope_limit:g} (raise it, or slice the clips)"
        )
    up = up_axis(a)
    fa = pose_features(a, up=up)
    fb = pose_features(b, up=up).reshape(b.num_frames, -1, 3)[:, perm].reshape(b.num_frames, -1)
    fb = _lerp_rows(fb, frame_positions(b, np.arange(frames_b) * step_b))
    if features == "positions+velocities":
        fa, fb = _with_velocities(fa, a.frame_time), _with_velocities(fb, step_b)
    from scipy.spatial.distance import cdist

    cost = cdist(fa, fb, "sqeuclidean")
    if min(cost.shape) > 1:
        path, total = dtw_path(cost, steps)
    else:  # one frame on a side: the only path matches every frame to it
        path, total = np.argwhere(np.ones(cost.shape, bool)), float(cost.sum())
    x, y = path[:, 0] * a.frame_time, path[:, 1] * step_b
    source_times = fit_time_warp(x, y, span_a, span_b, a.times, slope_limit=slope_limit)
    aligned = sample(b, source_times, frame_time=a.frame_time, translation=translation)
    return Alignment(path, np.column_stack([x, y]), source_times, aligned, total)


def _with_velocities(features: np.ndarray, dt: float) -> np.ndarray:
    """Features ``(F, D)`` with their per-second velocities appended, a tenth as heavy ``(F, 2D)``."""
    velocities = np.gradient(features, dt, axis=0) if len(features) > 1 else np.zeros_like(features)
    return np.hstack([features, 0.1 * velocities])


def _lerp_rows(rows: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Rows ``(F, D)`` linearly interpolated at fractional row indices ``u``."""
    i0 = np.minimum(np.floor(u).astype(np.int64), max(len(rows) - 2, 0))
    i1 = np.minimum(i0 + 1, len(rows) - 1)
    f = (u - i0)[:, None]
    return rows[i0] * (1.0 - f) + rows[i1] * f
