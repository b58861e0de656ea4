"""Proximal policy optimisation (Schulman et al. 2017) for Gymnasium environments: JAX for the update,
NumPy for acting.

After CleanRL's ``ppo_continuous_action.py`` (Huang et al. 2022, "The 37 implementation details of
PPO"): a Gaussian policy with a state-independent log standard deviation and a separate value
network (tanh MLPs, orthogonal initialisation, the policy's last layer scaled by 0.01),
generalised advantage estimation, the clipped surrogate objective, value loss and entropy bonus,
advantages normalised per minibatch, gradients clipped by their global norm, Adam (optax).
Observations are normalised by their running mean and variance (clipped at 10), rewards scaled
by the running deviation of the discounted return (as Gymnasium's ``NormalizeObservation`` and
``NormalizeReward`` wrappers CleanRL uses). Actions are clipped to the action space. An episode
cut off by time (truncated, not terminated) is bootstrapped with the value of its last state.

No maintained JAX PPO fits a CPU MuJoCo environment without PyTorch: Stable-Baselines-JAX
(``sbx-rl``) requires ``stable-baselines3`` and with it PyTorch; ``rejax`` and PureJaxRL compile
the whole training loop, environment included, with ``jax.jit``, so the environment must be
written in JAX (gymnax, Brax).

**Environments in worker processes**: ``envs`` > 1 runs each environment in a worker process
started with the ``spawn`` start method (a fresh interpreter; the caller's process is never
forked), ``envs=1`` in the caller's process. A worker is sent the policy's weights and the
observations' normalisation once per update and collects its whole share of the rollout on its
own, acting in NumPy (:class:`_Actor`): the environments never wait on each other or on the
trainer between steps. Stepping in lockstep (Gymnasium's ``AsyncVectorEnv``, one exchange per
step) kept two workers on two cores about half busy: 400 to 530 steps/s where two independent
environments make 930. While the workers collect, the observations' normalisation is held; it is
updated with the rollout's observations after it (rewards are scaled step by step as before).
A :class:`Policy` is plain arrays (:func:`write_policy`, :func:`read_policy`: an ``.npz``, no
pickles), so acting needs no JAX. Only :func:`train` imports JAX.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import PhysicsError
from ..io._npz import read_members, write_arrays

POLICY_FORMAT = "kinema-ppo-policy-1"
CURVE_COLUMNS = ("samples", "seconds", "episode_return", "episode_length", "step_reward", "samples_per_second")
_OBS_CLIP = 10.0


@dataclass(frozen=True)
class PPOSettings:
    """PPO's hyperparameters (CleanRL's defaults for MuJoCo unless said)."""

    steps: int = 2048  # samples per update, over all environments
    epochs: int = 10
    minibatches: int = 32
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip: float = 0.2
    learning_rate: float = 3e-4
    entropy: float = 0.0
    value_coef: float = 0.5
    max_grad_norm: float = 0.5
    hidden: tuple[int, ...] = (64, 64)
    log_std: float = 0.0  # initial log standard deviation of the actions
    normalize_reward: bool = True
    anneal_lr: bool = False  # the learning rate falls linearly to 0 over the time (or samples) budget, as CleanRL's


@dataclass
class Policy:
    """A Gaussian policy's weights and its observations' normalisation (NumPy arrays).

    ``actor`` and ``critic`` are lists of ``(W, b)`` with ``W`` ``(in, out)``; tanh between layers;
    the action's mean is the actor's output, its deviation ``exp(log_std)``.
    """

    actor: list[tuple[np.ndarray, np.ndarray]]
    critic: list[tuple[np.ndarray, np.ndarray]]
    log_std: np.ndarray
    obs_mean: np.ndarray
    obs_var: np.ndarray
    low: np.ndarray  # the action space's bounds
    high: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)  # what it was trained on (strings and numbers)
    curve: np.ndarray | None = None  # (updates, len(CURVE_COLUMNS)): the learning curve

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return _normalize(obs, self.obs_mean, self.obs_var)

    def mean(self, obs: np.ndarray) -> np.ndarray:
        """The action's mean for ``obs`` ``(..., obs_dim)`` (raw observations)."""
        return _mlp(self.actor, self.normalize(np.asarray(obs, dtype=np.float64)), np)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action (the mean, clipped to the action space)."""
        return np.clip(self.mean(obs), self.low, self.high)


def _mlp(layers: Sequence[tuple[Any, Any]], x: Any, xp: Any) -> Any:
    for i, (w, b) in enumerate(layers):
        x = x @ w + b
        if i < len(layers) - 1:
            x = xp.tanh(x)
    return x


def _orthogonal(rng: np.random.Generator, shape: tuple[int, int], gain: float) -> np.ndarray:
    a = rng.standard_normal(shape if shape[0] >= shape[1] else shape[::-1])
    q, r = np.linalg.qr(a)
    q *= np.sign(np.diag(r))
    return gain * (q if shape[0] >= shape[1] else q.T)


def init_policy(obs_dim: int, low: np.ndarray, high: np.ndarray, settings: PPOSettings, seed: int = 0) -> Policy:
    """A fresh policy: orthogonal weights (gain sqrt 2; the policy's output 0.01, the value's 1), zero biases."""
    rng = np.random.default_rng(seed)
    act_dim = len(low)

    def net(out: int, last_gain: float) -> list[tuple[np.ndarray, np.ndarray]]:
        sizes = (obs_dim, *settings.hidden, out)
        gains = [np.sqrt(2.0)] * len(settings.hidden) + [last_gain]
        return [(_orthogonal(rng, (a, b), g), np.zeros(b)) for a, b, g in zip(sizes[:-1], sizes[1:], gains)]

    return Policy(
        net(act_dim, 0.01),
        net(1, 1.0),
        np.full(act_dim, settings.log_std),
        np.zeros(obs_dim),
        np.ones(obs_dim),
        np.asarray(low, np.float64),
        np.asarray(high, np.float64),
    )


# -- the policy file ---------------------------------------------------------------------------------
def write_policy(policy: Policy, path: str | os.PathLike) -> None:
    """Write ``policy`` as an ``.npz`` of plain arrays (whole or not at all)."""
    arrays: dict[str, np.ndarray] = {
        "format": np.str_(POLICY_FORMAT),
        "log_std": policy.log_std,
        "obs_mean": policy.obs_mean,
        "obs_var": policy.obs_var,
        "low": policy.low,
        "high": policy.high,
    }
    for name, layers in (("actor", policy.actor), ("critic", policy.critic)):
        for i, (w, b) in enumerate(layers):
            arrays[f"{name}_w{i}"], arrays[f"{name}_b{i}"] = w, b
    if policy.curve is not None:
        arrays["curve"] = np.asarray(policy.curve, np.float64)
    for k, v in policy.meta.items():
        arrays[f"meta_{k}"] = np.str_(v) if isinstance(v, str) else np.float64(v)
    write_arrays(path, arrays)


def read_policy(path: str | os.PathLike) -> Policy:
    """The policy :func:`write_policy` wrote; anything else is a one-line :class:`PhysicsError`."""
    name = os.fspath(path)
    members = read_members(name, "policy file", PhysicsError)
    if str(members.get("format", "")) != POLICY_FORMAT:
        raise PhysicsError(f"{name}: not a policy file (no format {POLICY_FORMAT!r} in the archive)")

    def layers(net: str) -> list[tuple[np.ndarray, np.ndarray]]:
        out = []
        while f"{net}_w{len(out)}" in members and f"{net}_b{len(out)}" in members:
            out.append((members[f"{net}_w{len(out)}"], members[f"{net}_b{len(out)}"]))
        return out

    try:
        actor, critic = layers("actor"), layers("critic")
        arrays = {k: members[k] for k in ("log_std", "obs_mean", "obs_var", "low", "high")}
    except KeyError as exc:
        raise PhysicsError(f"{name}: not a policy file (no {exc.args[0]!r} in the archive)") from None
    problem = _check_policy(actor, critic, arrays)
    if problem:
        raise PhysicsError(f"{name}: a damaged policy file ({problem})")
    meta: dict[str, Any] = {}
    for k, v in members.items():
        if k.startswith("meta_"):
            meta[k[5:]] = str(v) if v.dtype.kind == "U" else float(v)
    curve = members.get("curve")
    if curve is not None and (curve.ndim != 2 or curve.shape[1] != len(CURVE_COLUMNS) or curve.dtype.kind != "f"):
        raise PhysicsError(f"{name}: a damaged policy file (curve must be (updates, {len(CURVE_COLUMNS)}) numbers)")
    f = np.float64
    return Policy(
        [(w.astype(f), b.astype(f)) for w, b in actor],
        [(w.astype(f), b.astype(f)) for w, b in critic],
        *(arrays[k].astype(f) for k in ("log_std", "obs_mean", "obs_var", "low", "high")),
        meta=meta,
        curve=None if curve is None else curve.astype(f),
    )


def _check_policy(actor: list, critic: list, arrays: dict[str, np.ndarray]) -> str | None:
    """What is wrong with the arrays of a policy file, or None."""
    if not actor or not critic:
        return "no layers"
    for a in [x for wb in actor + critic for x in wb] + list(arrays.values()):
        if a.dtype.kind != "f" or not np.all(np.isfinite(a)):
            return "its arrays must be finite numbers"
    obs_dim = len(arrays["obs_mean"])
    for net in (actor, critic):
        width = obs_dim
        for w, b in net:
            if w.ndim != 2 or w.shape[0] != width or b.shape != (w.shape[1],):
                return f"layer shapes {[w.shape for w, _ in net]} do not chain from {obs_dim} observations"
            width = w.shape[1]
    act_dim = actor[-1][0].shape[1]
    if critic[-1][0].shape[1] != 1:
        return "the value network must have one output"
    for k in ("log_std", "low", "high"):
        if arrays[k].shape != (act_dim,):
            return f"{k} must have {act_dim} numbers, got shape {arrays[k].shape}"
    if arrays["obs_var"].shape != (obs_dim,) or np.any(arrays["obs_var"] < 0):
        return f"obs_var must be {obs_dim} variances"
    return None


# -- running statistics ------------------------------------------------------------------------------
class _Running:
    """Running mean and variance of batches (Chan et al.'s parallel update, as Gymnasium's wrappers)."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.mean, self.var, self.count = np.zeros(shape), np.ones(shape), 1e-4

    def update(self, x: np.ndarray) -> None:
        m, v, n = x.mean(axis=0), x.var(axis=0), len(x)
        delta, total = m - self.mean, self.count + n
        self.mean = self.mean + delta * n / total
        self.var = (self.var * self.count + v * n + delta**2 * self.count * n / total) / total
        self.count = total


# -- training ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Progress:
    """One update's numbers, for the learning curve."""

    samples: int
    seconds: float
    episode_return: float  # mean over the episodes that ended since the last update (NaN: none did)
    episode_length: float  # in environment steps
    episodes: int
    samples_per_second: float
    step_reward: float  # mean reward per step of the rollout


class _Actor:
    """One environment, its running episode and its random numbers: collects rollouts with the
    weights it is given (NumPy), in a worker process or in the trainer's own."""

    def __init__(self, make_env: Callable[[], Any], index: int, seed: int) -> None:
        self.env = make_env()
        self.rng = np.random.default_rng((seed, index))
        obs, _ = self.env.reset(seed=seed + index)
        self.obs = np.asarray(obs, np.float64).reshape(-1)
        self.ep_ret, self.ep_len = 0.0, 0
        space = self.env.action_space
        self.low, self.high = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)

    def rollout(self, params: dict, obs_mean: np.ndarray, obs_var: np.ndarray, steps: int) -> dict[str, Any]:
        """``steps`` steps from the current state on, acting with ``params`` on observations
        normalised by ``obs_mean`` and ``obs_var``; an episode that ends is reset at once."""
        dim, acts = len(self.obs), len(self.low)
        out = {
            "raw": np.zeros((steps, dim)),
            "obs": np.zeros((steps, dim)),
            "act": np.zeros((steps, acts)),
            "logp": np.zeros(steps),
            "val": np.zeros(steps),
            "rew": np.zeros(steps),
            "done": np.zeros(steps),
        }
        cut_steps, cut_obs, finished_ret, finished_len = [], [], [], []
        std = np.exp(params["log_std"])
        for t in range(steps):  # sequential: each step needs the last observation
            norm = _normalize(self.obs, obs_mean, obs_var)
            mean = _mlp(params["actor"], norm, np)
            action = mean + std * self.rng.standard_normal(mean.shape)
            out["raw"][t], out["obs"][t], out["act"][t] = self.obs, norm, action
            out["logp"][t] = _log_prob(action, mean, params["log_std"], np)
            out["val"][t] = _mlp(params["critic"], norm, np)[0]
            obs, reward, terminated, truncated, _ = self.env.step(np.clip(action, self.low, self.high))
            obs = np.asarray(obs, np.float64).reshape(-1)
            out["rew"][t] = reward = float(reward)
            self.ep_ret += reward
            self.ep_len += 1
            if terminated or truncated:
                out["done"][t] = 1.0
                if truncated and not terminated:  # a time limit: bootstrapped with its last state's value
                    cut_steps.append(t)
                    cut_obs.append(obs)
                finished_ret.append(self.ep_ret)
                finished_len.append(self.ep_len)
                self.ep_ret, self.ep_len = 0.0, 0
                obs, _ = self.env.reset()
                obs = np.asarray(obs, np.float64).reshape(-1)
            self.obs = obs
        out["cut_steps"] = np.asarray(cut_steps, np.int64)
        out["cut_obs"] = np.asarray(cut_obs, np.float64).reshape(-1, dim)
        out["finished_ret"], out["finished_len"] = finished_ret, finished_len
        out["last"] = self.obs
        return out

    def close(self) -> None:
        self.env.close()


def _serve(conn: Any, make_env: Callable[[], Any], index: int, seed: int) -> None:
    """A worker process's loop: one :class:`_Actor`, rollouts on request, errors sent back."""
    import traceback

    actor: _Actor | None = None
    try:
        actor = _Actor(make_env, index, seed)
        conn.send(("ready", (len(actor.obs), actor.low, actor.high)))
        while True:
            message = conn.recv()
            if message[0] == "close":
                break
            conn.send(("rollout", actor.rollout(*message[1:])))
    except KeyboardInterrupt:
        pass
    except BaseException as exc:  # sent to the trainer, which raises it (a bug keeps its traceback)
        conn.send(("error", (exc if isinstance(exc, PhysicsError) else None, traceback.format_exc())))
    finally:
        if actor is not None:
            actor.close()
        conn.close()


class _Actors:
    """``envs`` copies of ``make_env()``: in spawned worker processes when ``envs`` > 1, else here."""

    def __init__(self, make_env: Callable[[], Any], envs: int, seed: int) -> None:
        self.local: _Actor | None = None
        self.workers: list[tuple[Any, Any]] = []
        if envs == 1:
            self.local = _Actor(make_env, 0, seed)
            self.obs_dim, self.low, self.high = len(self.local.obs), self.local.low, self.local.high
            return
        import multiprocessing

        context = multiprocessing.get_context("spawn")
        try:
            for i in range(envs):
                ours, theirs = context.Pipe()
                process = context.Process(target=_serve, args=(theirs, make_env, i, seed), daemon=True)
                process.start()
                theirs.close()
                self.workers.append((ours, process))
            self.obs_dim, self.low, self.high = [self._receive(i, "ready") for i in range(envs)][0]
        except BaseException:
            self.close()
            raise

    def _receive(self, i: int, kind: str) -> Any:
        conn, process = self.workers[i]
        try:
            got, value = conn.recv()
        except EOFError:
            process.join(5)
            raise RuntimeError(f"environment worker {i} exited (code {process.exitcode})") from None
        if got == "error":
            exc, trace = value
            if exc is not None:
                raise exc
            raise RuntimeError(f"environment worker {i} failed:\n{trace}")
        assert got == kind, (got, kind)
        return value

    def rollout(self, params: dict, obs_mean: np.ndarray, obs_var: np.ndarray, steps: int) -> list[dict[str, Any]]:
        """Each environment's ``steps`` steps, collected in parallel."""
        if self.local is not None:
            return [self.local.rollout(params, obs_mean, obs_var, steps)]
        for conn, _ in self.workers:
            conn.send(("rollout", params, obs_mean, obs_var, steps))
        return [self._receive(i, "rollout") for i in range(len(self.workers))]

    def close(self) -> None:
        if self.local is not None:
            self.local.close()
        for conn, process in self.workers:
            with contextlib.suppress(OSError, ValueError):  # a worker that already exited
                conn.send(("close",))
            process.join(10)
            if process.is_alive():
                process.terminate()
                process.join(5)
            conn.close()
        self.workers = []


def _batch(
    parts: list[dict[str, Any]],
    params: dict,
    obs_mean: np.ndarray,
    obs_var: np.ndarray,
    ret_stats: _Running,
    discounted: np.ndarray,
    s: PPOSettings,
) -> dict[str, np.ndarray]:
    """The environments' rollouts as one flat batch ``(steps * envs, ...)``: rewards scaled by the
    running deviation of the discounted return (step by step, as before acting in parallel), time
    limits bootstrapped, GAE advantages and returns."""
    stack = {k: np.stack([p[k] for p in parts], axis=1) for k in ("obs", "act", "logp", "val", "rew", "done")}
    rew, done = stack["rew"], stack["done"]
    scaled = rew.copy()
    if s.normalize_reward:
        for t in range(len(rew)):  # sequential: the running return of each environment
            discounted[:] = discounted * s.gamma + rew[t]
            ret_stats.update(discounted)
            scaled[t] = rew[t] / np.sqrt(ret_stats.var + 1e-8)
            discounted[done[t] > 0] = 0.0
    for i, p in enumerate(parts):
        if len(p["cut_steps"]):
            final = _normalize(p["cut_obs"], obs_mean, obs_var)
            scaled[p["cut_steps"], i] += s.gamma * _mlp(params["critic"], final, np)[:, 0]
    last = _normalize(np.stack([p["last"] for p in parts]), obs_mean, obs_var)
    adv, ret = _gae(scaled, stack["val"], done, _mlp(params["critic"], last, np)[:, 0], s.gamma, s.gae_lambda)
    n = rew.size
    return {
        "obs": stack["obs"].reshape(n, -1),
        "act": stack["act"].reshape(n, -1),
        "logp": stack["logp"].reshape(n),
        "adv": adv.reshape(n),
        "ret": ret.reshape(n),
        "val": stack["val"].reshape(n),
    }


def train(
    make_env: Callable[[], Any],
    *,
    envs: int = 1,
    seconds: float | None = None,
    samples: int | None = None,
    seed: int = 0,
    settings: PPOSettings | None = None,
    policy: Policy | None = None,
    progress: Callable[[Progress], None] | None = None,
    select: Callable[[Policy], float] | None = None,
    select_every: int = 5,
) -> tuple[Policy, list[Progress]]:
    """Train a policy on ``envs`` copies of ``make_env()`` for ``seconds`` of wall time or ``samples``
    environment steps (whichever comes first; at least one update). Returns it and its learning curve.

    ``select``: a score of a policy (higher is better, e.g. the return of a deterministic test
    episode), taken after every ``select_every`` updates and after the last: the policy returned is
    the best scored one (``meta``: ``kept_samples``, ``kept_score``), as early stopping keeps the best
    validation model. Without it, the last.

    With ``envs`` > 1 the environments run in spawned processes, which import the caller's main
    module: a script that calls this must guard its work with ``if __name__ == "__main__":``.
    ``make_env`` must be picklable (a module-level function, a ``functools.partial`` of a class)."""
    try:
        import jax
        import jax.numpy as jnp
        import optax
    except ImportError:
        raise PhysicsError("training needs JAX and optax: pip install 'kinema[learn]'") from None
    s = settings or PPOSettings()
    if envs < 1:
        raise PhysicsError(f"envs must be 1 or more, got {envs}")
    if seconds is None and samples is None:
        raise PhysicsError("train needs a time (seconds) or a number of samples")
    steps = max(s.steps // envs, 1)
    batch = steps * envs
    minibatch = max(batch // s.minibatches, 1)
    actors = _Actors(make_env, envs, seed)
    try:
        obs_dim, low, high = actors.obs_dim, actors.low, actors.high
        pol = policy or init_policy(obs_dim, low, high, s, seed)
        obs_stats = _Running((obs_dim,))
        obs_stats.mean, obs_stats.var = pol.obs_mean.copy(), pol.obs_var.copy()
        ret_stats = _Running(())
        discounted = np.zeros(envs)
        params = _to_jax(pol, jnp)
        adam = optax.inject_hyperparams(optax.adam)(learning_rate=s.learning_rate, eps=1e-5)
        tx = optax.chain(optax.clip_by_global_norm(s.max_grad_norm), adam)
        opt_state = tx.init(params)
        update = _update_fn(jax, jnp, optax, tx, s)
        rng = np.random.default_rng(seed)
        curve: list[Progress] = []
        best: tuple[Policy, float, int] | None = None
        start = time.perf_counter()
        done_samples = 0
        while True:
            rollout_start = time.perf_counter()
            np_params = _to_numpy(params)
            held = (obs_stats.mean.copy(), obs_stats.var.copy())  # the normalisation this rollout acts with
            parts = actors.rollout(np_params, *held, steps)
            data = _batch(parts, np_params, *held, ret_stats, discounted, s)
            obs_stats.update(np.concatenate([p["raw"] for p in parts]))
            rollout_seconds = time.perf_counter() - rollout_start
            if s.anneal_lr:
                share = _remaining(time.perf_counter() - start, seconds, done_samples, samples)
                opt_state[1].hyperparams["learning_rate"] = jnp.asarray(s.learning_rate * share, jnp.float32)
            for _ in range(s.epochs):
                order = rng.permutation(batch)
                for a in range(0, batch - minibatch + 1, minibatch):
                    idx = order[a : a + minibatch]
                    params, opt_state = update(params, opt_state, {k: v[idx] for k, v in data.items()})
            done_samples += batch
            elapsed = time.perf_counter() - start
            point = _progress(parts, done_samples, elapsed, batch / rollout_seconds if rollout_seconds > 0 else np.inf)
            curve.append(point)
            if progress is not None:
                progress(point)
            last = (seconds is not None and elapsed >= seconds) or (samples is not None and done_samples >= samples)
            if select is not None and (len(curve) % select_every == 0 or last):
                candidate = _from_jax(params, pol, held)  # with the normalisation its last batch was made with
                score = float(select(candidate))
                if best is None or score > best[1]:
                    best = (candidate, score, done_samples)
            if last:
                break
    finally:
        actors.close()
    if best is not None:
        out = best[0]
        out.meta.update({"kept_samples": float(best[2]), "kept_score": best[1]})
    else:
        out = _from_jax(params, pol, held)
    out.curve = np.array([[getattr(p, k) for k in CURVE_COLUMNS] for p in curve], np.float64)
    return out, curve


def _remaining(elapsed: float, seconds: float | None, done: int, samples: int | None) -> float:
    """The share of the budget (time or samples, whichever is nearer its end) not yet used."""
    shares = [1 - elapsed / seconds] if seconds else []
    shares += [1 - done / samples] if samples else []
    return max(min(shares, default=1.0), 0.0)


def _progress(parts: list[dict[str, Any]], samples: int, seconds: float, rate: float) -> Progress:
    """One update's point of the learning curve, from the environments' rollouts."""
    finished_ret = [r for p in parts for r in p["finished_ret"]]
    finished_len = [n for p in parts for n in p["finished_len"]]
    return Progress(
        samples,
        seconds,
        float(np.mean(finished_ret)) if finished_ret else float("nan"),
        float(np.mean(finished_len)) if finished_len else float("nan"),
        len(finished_ret),
        rate,
        float(np.mean([p["rew"].mean() for p in parts])),  # the raw reward per step
    )


def _normalize(obs: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """Observations by their running mean and variance, clipped at 10 deviations."""
    return np.clip((obs - mean) / np.sqrt(var + 1e-8), -_OBS_CLIP, _OBS_CLIP)


def _log_prob(action: Any, mean: Any, log_std: Any, xp: Any) -> Any:
    z = (action - mean) / xp.exp(log_std)
    return -0.5 * xp.sum(z**2, axis=-1) - xp.sum(log_std) - 0.5 * mean.shape[-1] * np.log(2 * np.pi)


def _gae(
    rewards: np.ndarray, values: np.ndarray, dones: np.ndarray, last: np.ndarray, gamma: float, lam: float
) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimates and returns; ``dones[t]``: the episode ended at step t."""
    adv = np.zeros_like(rewards)
    running = np.zeros(rewards.shape[1])
    for t in reversed(range(len(rewards))):  # sequential: each estimate needs the next
        alive = 1.0 - dones[t]
        next_value = last if t == len(rewards) - 1 else values[t + 1]
        delta = rewards[t] + gamma * next_value * alive - values[t]
        running = delta + gamma * lam * alive * running
        adv[t] = running
    return adv, adv + values


def _to_jax(policy: Policy, jnp: Any) -> dict:
    return {
        "actor": [(jnp.asarray(w, jnp.float32), jnp.asarray(b, jnp.float32)) for w, b in policy.actor],
        "critic": [(jnp.asarray(w, jnp.float32), jnp.asarray(b, jnp.float32)) for w, b in policy.critic],
        "log_std": jnp.asarray(policy.log_std, jnp.float32),
    }


def _to_numpy(params: dict) -> dict:
    return {
        "actor": [(np.asarray(w, np.float64), np.asarray(b, np.float64)) for w, b in params["actor"]],
        "critic": [(np.asarray(w, np.float64), np.asarray(b, np.float64)) for w, b in params["critic"]],
        "log_std": np.asarray(params["log_std"], np.float64),
    }


def _from_jax(params: dict, template: Policy, stats: tuple[np.ndarray, np.ndarray]) -> Policy:
    p = _to_numpy(params)
    return Policy(p["actor"], p["critic"], p["log_std"], stats[0].copy(), stats[1].copy(), template.low, template.high)


def _update_fn(jax: Any, jnp: Any, optax: Any, tx: Any, s: PPOSettings) -> Callable:
    """One minibatch step of PPO's loss (jitted)."""

    def loss(params: dict, b: dict) -> Any:
        mean = _mlp(params["actor"], b["obs"], jnp)
        logp = _log_prob(b["act"], mean, params["log_std"], jnp)
        ratio = jnp.exp(logp - b["logp"])
        adv = (b["adv"] - b["adv"].mean()) / (b["adv"].std() + 1e-8)
        policy_loss = jnp.maximum(-adv * ratio, -adv * jnp.clip(ratio, 1 - s.clip, 1 + s.clip)).mean()
        value = _mlp(params["critic"], b["obs"], jnp)[:, 0]
        clipped = b["val"] + jnp.clip(value - b["val"], -s.clip, s.clip)
        value_loss = 0.5 * jnp.maximum((value - b["ret"]) ** 2, (clipped - b["ret"]) ** 2).mean()
        entropy = jnp.sum(params["log_std"] + 0.5 * jnp.log(2 * jnp.pi * jnp.e))
        return policy_loss - s.entropy * entropy + s.value_coef * value_loss

    @jax.jit
    def update(params: dict, opt_state: Any, b: dict) -> tuple[dict, Any]:
        b = {k: jnp.asarray(v, jnp.float32) for k, v in b.items()}
        grads = jax.grad(loss)(params, b)
        updates, opt_state = tx.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state

    return update
