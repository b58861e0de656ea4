"""Training a phase-functioned network on a CPU in minutes: Adam (optax) on JAX.

JAX is imported here only, when training starts (the ``learn`` extra); the same code runs on a
GPU where JAX has one. The loss is the mean squared error of the normalised outputs
(:mod:`.data`), over short rollouts: runs of ``rollout`` consecutive training rows of one clip in
which, after the first, the previous pose in is the one the network gave (:func:`windows`). An
epoch shuffles the rollouts (from the seed) into minibatches, as many as cover the training rows
once, and runs them as one compiled loop (``jax.lax.scan``), so Python is called once per epoch;
dropout drops each layer's input (the paper's). The compiled functions are kept per settings, so
trainings of the same settings and shapes compile once. Training stops after ``epochs``, or before
an epoch that would end past the time budget (``minutes``, counted from the start, compilation included), and keeps the
parameters of the epoch with the lowest validation loss (the last one without validation rows).
Given the seed, it is deterministic on one machine.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from ..errors import LearnError
from . import network
from .data import TrainingData, groups, normalization
from .model import Model

# The default width. Each layer is 4 matrix products (one per control point), so an epoch's cost grows
# with the width squared: on this project's 2-core machine (shared, load 2.4-3.3), an epoch of the
# GAMES-105 clips (1860 rows, minibatches of 32) takes 0.15 s at 128 units, 0.27 s at 256, 0.66 s at
# 512 and 2.3 s at 1024; of LaFAN1's 4-minute walk, mirrored (14166 rows), 2.3 s at 256 and 5.6 s at
# 512. Per epoch 512 units learn a little more than 256 (LaFAN1, 3 epochs: validation 0.219 against
# 0.223), per minute less (GAMES-105 after 30 s: best validation 0.050 at 256, 0.052 at 128, 0.057
# at 512, 0.085 at 1024). 256 is the width for minutes on a CPU; the paper's 512 is --hidden 512.
HIDDEN = 256

# progress(epoch, epochs, loss, validation loss or None, seconds left)
ProgressCallback = Callable[[int, int, float, "float | None", float], None]


@dataclass
class TrainSettings:
    """How to train (see the module's description): ``hidden`` units per hidden layer, ``dropout`` (the
    share of each layer's inputs dropped), ``batch`` rollouts per minibatch, Adam's ``learning_rate``,
    ``epochs`` at most, ``minutes`` of budget (None: no limit), ``seed``, ``validation`` share of rows
    held out (in blocks, :meth:`.data.TrainingData.validation_rows`), input group ``weights``, and
    ``input_noise``: the standard deviation (in normalised units) of Gaussian noise added to the previous
    pose's inputs, ``rollout``: frames trained in a row, the network's own pose fed back after the first
    (short rollouts), and ``l1``: the weight of the paper's L1 regularisation (the mean absolute weight).
    The network runs on its own outputs, and trained frame by frame it does not stop: measured on LaFAN1's
    walk (256 units, the 60 s test script of starts, stops and turns; one seed each, load 2.4-8.7):

    * frame by frame, 1.5 min: velocity error 0.30 m/s, peak joint speed 2.0x the clips', idle jitter
      1.0 m/s (goal 0.21), skating 0.30; with noise 0.2: 0.26 m/s, 1.2x, 1.3 m/s, 0.32;
    * rollouts of 8 and noise 0.1, 1.5 min: 0.15 m/s, 1.16x, 0.85 m/s, 0.19; with the runtime's stand
      amount (:mod:`.runtime`) 0.12 m/s, 1.29x, 0.30 m/s, 0.13; 4 min: 0.09 m/s, 1.21x, 0.31 m/s, 0.19;
      12 min (unmirrored, ``kinema learn pfnn --minutes 12``): 0.14 m/s, 1.44x, 0.16 m/s, 0.17, and with
      the runtime's feedback of 0.4 (:data:`.runtime.SMOOTH`) 0.12 m/s, 1.05x, 0.15 m/s, 0.15;
    * and L1 0.01, 4 min (34 epochs against 48 at a higher load): 0.22 m/s, 1.11x, 0.24 m/s, 0.24.

    Rollouts of 8 with noise 0.1 are the default; L1 is off (no clear gain at equal time)."""

    hidden: int = HIDDEN
    dropout: float = 0.3
    batch: int = 32
    learning_rate: float = 1e-3
    epochs: int = 1000
    minutes: float | None = 5.0
    seed: int = 0
    validation: float = 0.1
    weights: dict[str, float] = field(default_factory=dict)
    input_noise: float = 0.1
    rollout: int = 8
    l1: float = 0.0

    def check(self) -> None:
        if self.hidden < 1 or self.batch < 1 or self.epochs < 1:
            raise LearnError(
                f"hidden, batch and epochs must be 1 or more, got {self.hidden}, {self.batch}, {self.epochs}"
            )
        if not 0 <= self.dropout < 1 or not 0 <= self.validation < 1:
            raise LearnError(f"dropout and validation are shares in [0, 1), got {self.dropout}, {self.validation}")
        if not self.input_noise >= 0 or not self.l1 >= 0:
            raise LearnError(f"input noise and L1 must be 0 or more, got {self.input_noise}, {self.l1}")
        if self.rollout < 1:
            raise LearnError(f"rollout must be 1 frame or more, got {self.rollout}")
        if not self.learning_rate > 0 or (self.minutes is not None and not self.minutes > 0):
            raise LearnError(f"learning rate and minutes must be positive, got {self.learning_rate}, {self.minutes}")


def _jax() -> tuple[Any, Any, Any]:
    try:
        import jax
        import jax.numpy as jnp
        import optax
    except ImportError as exc:
        raise LearnError(f"training needs JAX and optax (pip install 'kinema[learn]'): {exc}") from None
    return jax, jnp, optax


def windows(data: TrainingData, rows: np.ndarray, length: int) -> np.ndarray:
    """The first rows ``(W,)`` of every run of ``length`` consecutive rows of one clip, all of them in ``rows``
    (a mask): the short rollouts training feeds the network's own poses back along."""
    n = data.num_rows
    if n < length:
        return np.zeros(0, np.int64)
    first = np.arange(n - length + 1)
    last = first + length - 1
    same = (data.clip[last] == data.clip[first]) & (data.frame[last] - data.frame[first] == length - 1)
    out = np.concatenate([[0], np.cumsum(~rows)])
    return first[same & (out[last + 1] == out[first])]


@lru_cache(maxsize=8)
def _compiled(
    dropout: float, batch: int, learning_rate: float, rollout: int, input_noise: float, l1: float
) -> tuple[Any, Callable, Callable, Any]:
    """The optimiser, the jitted epoch ``(params, state, key, x, y, p, first, feed) -> (params, state, key,
    loss)`` and the jitted loss without dropout, noise or rollout ``(params, x, y, p) -> loss`` on rows
    ``(N, 1, D)``; kept for the same settings (trainings of the same shapes compile once). ``first``: the
    rollouts' first rows; ``feed``: ``noisy (Din,)`` marks the inputs that get noise, ``into`` and ``from_``
    the previous pose's input columns and the output columns that are that pose, whose normalised values
    map as ``x = y * scale + shift``. ``batch`` rollouts make a minibatch (at most as many as there are)."""
    jax, jnp, optax = _jax()
    keep = 1.0 - dropout
    opt = optax.adam(learning_rate)

    def mse(params: Any, x: Any, y: Any, p: Any, key: Any = None, feed: Any = None) -> Any:
        """The mean squared error over rollouts ``x (B, R, Din)``: after the first frame, the previous pose
        is the one the network gave (sequential over the R frames: one compiled scan)."""
        if key is None:  # evaluation: each row on its own, no dropout or noise
            return jnp.mean((network.forward(params, x[:, 0], p[:, 0], jnp) - y[:, 0]) ** 2)

        def frame(given: Any, step: Any) -> Any:
            k, xk, yk, pk, sub = step
            fed = xk.at[:, feed["into"]].set(given[:, feed["from_"]] * feed["scale"] + feed["shift"])
            xk = jnp.where(k > 0, fed, xk)
            noise_key, drop_key = jax.random.split(sub)
            if input_noise > 0:
                xk = xk + input_noise * feed["noisy"] * jax.random.normal(noise_key, xk.shape, xk.dtype)
            drop = None
            if dropout > 0:
                layer_keys = jax.random.split(drop_key, network.LAYERS)

                def drop(i: int, h: Any) -> Any:
                    return jnp.where(jax.random.bernoulli(layer_keys[i], keep, h.shape), h / keep, 0.0)

            out = network.forward(params, xk, pk, jnp, drop)
            return out, jnp.mean((out - yk) ** 2)

        steps = (jnp.arange(x.shape[1]), x.swapaxes(0, 1), y.swapaxes(0, 1), p.swapaxes(0, 1))
        _, errors = jax.lax.scan(frame, jnp.zeros_like(y[:, 0]), (*steps, jax.random.split(key, x.shape[1])))
        return errors.mean()

    def objective(params: Any, x: Any, y: Any, p: Any, key: Any, feed: Any) -> Any:
        value = mse(params, x, y, p, key, feed)
        if l1 > 0:  # the paper's L1 regularisation: the mean absolute weight of each layer
            value = value + l1 * sum(jnp.mean(jnp.abs(params[f"w{i}"])) for i in range(network.LAYERS))
        return value

    @jax.jit
    def epoch(params: Any, state: Any, key: Any, x: Any, y: Any, p: Any, first: Any, feed: Any) -> Any:
        def step(carry: Any, idx: Any) -> Any:
            params, state, key = carry
            key, sub = jax.random.split(key)
            rows = idx[:, None] + jnp.arange(rollout)[None]
            value, grads = jax.value_and_grad(objective)(params, x[rows], y[rows], p[rows], sub, feed)
            updates, state = opt.update(grads, state, params)
            return (optax.apply_updates(params, updates), state, key), value

        key, sub = jax.random.split(key)
        size = min(batch, first.shape[0])
        n = max(first.shape[0] // (size * rollout), 1)
        order = first[jax.random.permutation(sub, first.shape[0])[: n * size]].reshape(n, size)
        (params, state, key), losses = jax.lax.scan(step, (params, state, key), order)
        return params, state, key, losses.mean()

    return opt, epoch, jax.jit(mse), jax


def train(
    data: TrainingData,
    settings: TrainSettings | None = None,
    progress: ProgressCallback | None = None,
    **given: Any,
) -> Model:
    """Train a phase-functioned network on ``data`` (see the module's description); keyword arguments
    override ``settings``' fields. ``progress`` is called after each epoch."""
    s = TrainSettings(**{**asdict(settings or TrainSettings()), **given})
    s.check()
    held = data.validation_rows(s.validation, s.seed) if s.validation > 0 else np.zeros(data.num_rows, bool)
    rows = ~held
    if rows.sum() < 2:
        raise LearnError(f"{data.num_rows} rows is too little data to train on")
    norm = normalization(data.x, data.y, rows, data.input_layout, s.weights)

    jax, jnp, _ = _jax()
    x = ((data.x - norm.x_mean) / norm.x_std).astype(np.float32)
    y = ((data.y - norm.y_mean) / norm.y_std).astype(np.float32)
    p = data.phase.astype(np.float32)
    first = windows(data, rows, s.rollout)
    if len(first) < 1:
        raise LearnError(f"no {s.rollout} consecutive training rows of one clip to roll out (try a shorter --rollout)")
    train_set = (x, y, p, first, {k: jnp.asarray(v) for k, v in _feed(data, norm).items()})
    valid_set = (x[held][:, None], y[held][:, None], p[held][:, None])
    began = time.perf_counter()
    opt, epoch, evaluate, jax = _compiled(s.dropout, s.batch, s.learning_rate, s.rollout, s.input_noise, s.l1)
    params = network.initial_parameters(data.x.shape[1], s.hidden, data.y.shape[1], s.seed)
    jparams = jax.tree_util.tree_map(jax.numpy.asarray, params)
    state = opt.init(jparams)
    key = jax.random.PRNGKey(s.seed)
    deadline = None if s.minutes is None else began + 60.0 * s.minutes
    best, best_loss, best_epoch, history = params, np.inf, 0, []
    last = 0.0
    for e in range(1, s.epochs + 1):  # sequential: each epoch continues the last
        if deadline is not None and e > 1 and time.perf_counter() + last > deadline:
            break
        start = time.perf_counter()
        jparams, state, key, loss = epoch(jparams, state, key, *train_set)
        val = float(evaluate(jparams, *valid_set)) if held.any() else None
        loss = float(loss)
        now = time.perf_counter()
        last = now - start if e > 1 else 0.0  # the first epoch's time is mostly compiling: no estimate
        history.append((now - began, loss, np.nan if val is None else val))
        score = loss if val is None else val
        if not np.isfinite(loss):
            break
        if score < best_loss:
            best = {k: np.asarray(v) for k, v in jparams.items()}
            best_loss, best_epoch = score, e
        if progress is not None:
            left = (s.epochs - e) * (last if e > 1 else now - start)
            if deadline is not None:
                left = min(left, max(deadline - now, 0.0))
            progress(e, s.epochs, loss, val, left)
    if best_epoch == 0:
        raise LearnError("training diverged: the loss is not finite from the first epoch (try a smaller learning rate)")
    db = data.db
    clips = [c.label for c in db.clips]
    out = groups(data.output_layout)
    stillest = int(np.argmin(np.linalg.norm(data.y[:, out["root_velocity"]], axis=1)))
    pose = np.concatenate([data.y[stillest, out["joint_position"]], data.y[stillest, out["joint_velocity"]]])
    settings_out = {
        **asdict(s),
        "epochs_run": len(history),
        "best_epoch": best_epoch,
        "seconds": time.perf_counter() - began,
        "rows": int(rows.sum()),
        "validation_rows": int(held.sum()),
        "clips": clips,
        "jax": jax.__version__,
    }
    return Model.of_database(
        db,
        best,
        norm,
        start_pose=pose,
        start_phase=float(data.phase[stillest]),
        history=np.array(history, np.float64).reshape(-1, 3),
        settings=settings_out,
    )


def _feed(data: TrainingData, norm: Any) -> dict[str, np.ndarray]:
    """What :func:`_compiled` needs to add noise to and feed back the previous pose (normalised columns)."""
    cols_in, cols_out = groups(data.input_layout), groups(data.output_layout)
    noisy = np.zeros(data.x.shape[1], np.float32)
    into = np.concatenate([np.arange(data.x.shape[1])[cols_in[g]] for g in ("joint_position", "joint_velocity")])
    from_ = np.concatenate([np.arange(data.y.shape[1])[cols_out[g]] for g in ("joint_position", "joint_velocity")])
    noisy[into] = 1.0
    scale = norm.y_std[from_] / norm.x_std[into]
    shift = (norm.y_mean[from_] - norm.x_mean[into]) / norm.x_std[into]
    return {"noisy": noisy, "into": into, "from_": from_, "scale": scale, "shift": shift}
