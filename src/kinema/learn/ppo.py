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

**Environments in worker processes**: ``envs`` > 1 runs them in Gymnasium's
``AsyncVectorEnv`` with the ``spawn`` start method (fresh interpreters; the caller's process is
never forked), ``envs=1`` in the caller's process. The policy acts on all of them at once,
in NumPy; a :class:`Policy` is plain arrays (:func:`write_policy`, :func:`read_policy`: an
``.npz``, no pickles), so acting needs no JAX. Only :func:`train` imports JAX.
"""

from __future__ import annotations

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
        return np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + 1e-8), -_OBS_CLIP, _OBS_CLIP)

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


def vector_env(make_env: Callable[[], Any], envs: int, seed: int) -> Any:
    """``envs`` copies of ``make_env()`` (picklable: it is sent to spawned workers), auto-reset in the same step."""
    import gymnasium

    mode = gymnasium.vector.AutoresetMode.SAME_STEP
    fns = [make_env] * envs
    if envs == 1:
        return gymnasium.vector.SyncVectorEnv(fns, autoreset_mode=mode)
    return gymnasium.vector.AsyncVectorEnv(fns, context="spawn", autoreset_mode=mode)


class _Rollout:
    """One rollout's buffers ``(steps, envs, ...)`` and the episodes' running sums across rollouts."""

    def __init__(
        self,
        steps: int,
        envs: int,
        obs_dim: int,
        act_dim: int,
        s: PPOSettings,
        obs_stats: _Running,
        ret_stats: _Running,
    ) -> None:
        self.s, self.obs_stats, self.ret_stats = s, obs_stats, ret_stats
        self.obs, self.act = np.zeros((steps, envs, obs_dim)), np.zeros((steps, envs, act_dim))
        self.logp, self.val = np.zeros((steps, envs)), np.zeros((steps, envs))
        self.rew, self.done = np.zeros((steps, envs)), np.zeros((steps, envs))
        self.discounted = np.zeros(envs)
        self.ep_ret, self.ep_len = np.zeros(envs), np.zeros(envs, np.int64)
        self.finished_ret: list[float] = []
        self.finished_len: list[int] = []

    def collect(
        self, venv: Any, obs: np.ndarray, params: dict, low: np.ndarray, high: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """Fill the buffers from ``obs`` on, acting with ``params`` (NumPy); the last observation."""
        s = self.s
        self.finished_ret, self.finished_len = [], []
        for t in range(len(self.obs)):  # sequential: each step needs the last observation
            self.obs_stats.update(obs)
            norm = _normalize(obs, self.obs_stats)
            mean = _mlp(params["actor"], norm, np)
            action = mean + np.exp(params["log_std"]) * rng.standard_normal(mean.shape)
            value = _mlp(params["critic"], norm, np)[:, 0]
            logp = _log_prob(action, mean, params["log_std"], np)
            next_obs, reward, terminated, truncated, info = venv.step(np.clip(action, low, high))
            reward = np.asarray(reward, np.float64)
            self.ep_ret += reward
            self.ep_len += 1
            if s.normalize_reward:
                self.discounted = self.discounted * s.gamma + reward
                self.ret_stats.update(self.discounted)
                scaled = reward / np.sqrt(self.ret_stats.var + 1e-8)
            else:
                scaled = reward.copy()
            ended = np.logical_or(terminated, truncated)
            cut = np.flatnonzero(np.asarray(truncated) & ~np.asarray(terminated))
            if len(cut):  # bootstrap a time limit with the value of the state it cut off
                final = np.stack([np.asarray(info["final_obs"][i], np.float64) for i in cut])
                scaled[cut] += s.gamma * _mlp(params["critic"], _normalize(final, self.obs_stats), np)[:, 0]
            for i in np.flatnonzero(ended):
                self.finished_ret.append(float(self.ep_ret[i]))
                self.finished_len.append(int(self.ep_len[i]))
                self.ep_ret[i], self.ep_len[i], self.discounted[i] = 0.0, 0, 0.0
            self.obs[t], self.act[t], self.logp[t], self.val[t] = norm, action, logp, value
            self.rew[t], self.done[t] = scaled, ended
            obs = np.asarray(next_obs, np.float64)
        return obs

    def batch(self, params: dict, obs: np.ndarray) -> dict[str, np.ndarray]:
        """The rollout as one flat batch, with GAE advantages and returns bootstrapped from ``obs``."""
        last_value = _mlp(params["critic"], _normalize(obs, self.obs_stats), np)[:, 0]
        adv, ret = _gae(self.rew, self.val, self.done, last_value, self.s.gamma, self.s.gae_lambda)
        n = self.rew.size
        return {
            "obs": self.obs.reshape(n, -1),
            "act": self.act.reshape(n, -1),
            "logp": self.logp.reshape(n),
            "adv": adv.reshape(n),
            "ret": ret.reshape(n),
            "val": self.val.reshape(n),
        }

    def progress(self, samples: int, seconds: float, samples_per_second: float) -> Progress:
        scale = np.sqrt(self.ret_stats.var + 1e-8) if self.s.normalize_reward else 1.0
        return Progress(
            samples,
            seconds,
            float(np.mean(self.finished_ret)) if self.finished_ret else float("nan"),
            float(np.mean(self.finished_len)) if self.finished_len else float("nan"),
            len(self.finished_ret),
            samples_per_second,
            float(self.rew.mean() * scale),
        )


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
) -> tuple[Policy, list[Progress]]:
    """Train a policy on ``envs`` copies of ``make_env()`` for ``seconds`` of wall time or ``samples``
    environment steps (whichever comes first; at least one update). Returns it and its learning curve.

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
    venv = vector_env(make_env, envs, seed)
    try:
        space = venv.single_action_space
        obs_dim = int(np.prod(venv.single_observation_space.shape))
        low, high = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)
        pol = policy or init_policy(obs_dim, low, high, s, seed)
        obs_stats = _Running((obs_dim,))
        obs_stats.mean, obs_stats.var = pol.obs_mean.copy(), pol.obs_var.copy()
        ret_stats = _Running(())
        params = _to_jax(pol, jnp)
        tx = optax.chain(optax.clip_by_global_norm(s.max_grad_norm), optax.adam(s.learning_rate, eps=1e-5))
        opt_state = tx.init(params)
        update = _update_fn(jax, jnp, optax, tx, s)
        rng = np.random.default_rng(seed)

        rollout = _Rollout(steps, envs, obs_dim, len(low), s, obs_stats, ret_stats)
        obs, _ = venv.reset(seed=seed)
        obs = np.asarray(obs, np.float64)
        curve: list[Progress] = []
        start = time.perf_counter()
        done_samples = 0
        while True:
            rollout_start = time.perf_counter()
            np_params = _to_numpy(params)
            obs = rollout.collect(venv, obs, np_params, low, high, rng)
            data = rollout.batch(np_params, obs)
            rollout_seconds = time.perf_counter() - rollout_start
            for _ in range(s.epochs):
                order = rng.permutation(batch)
                for a in range(0, batch - minibatch + 1, minibatch):
                    idx = order[a : a + minibatch]
                    params, opt_state = update(params, opt_state, {k: v[idx] for k, v in data.items()})
            done_samples += batch
            elapsed = time.perf_counter() - start
            point = rollout.progress(done_samples, elapsed, batch / rollout_seconds if rollout_seconds > 0 else np.inf)
            curve.append(point)
            if progress is not None:
                progress(point)
            if (seconds is not None and elapsed >= seconds) or (samples is not None and done_samples >= samples):
                break
    finally:
        venv.close()
    out = _from_jax(params, pol, obs_stats)
    out.curve = np.array([[getattr(p, k) for k in CURVE_COLUMNS] for p in curve], np.float64)
    return out, curve


def _normalize(obs: np.ndarray, stats: _Running) -> np.ndarray:
    return np.clip((obs - stats.mean) / np.sqrt(stats.var + 1e-8), -_OBS_CLIP, _OBS_CLIP)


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


def _from_jax(params: dict, template: Policy, stats: _Running) -> Policy:
    p = _to_numpy(params)
    return Policy(
        p["actor"], p["critic"], p["log_std"], stats.mean.copy(), stats.var.copy(), template.low, template.high
    )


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
