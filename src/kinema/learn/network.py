"""The phase-functioned network (Holden, Komura and Saito 2017): three layers whose weights follow the phase.

Each layer's weights and biases are 4 control points (``w (4, out, in)``, ``b (4, out)``); at a phase
they are the cubic Catmull-Rom blend of :func:`.phase.catmull_rom`. Blending is linear, so the layer
is computed as the same blend of the 4 control points' outputs: one matrix product for a whole
batch of phases, equal to blending the weights first. Hidden layers are ELU; the last is linear.

:func:`forward` is written once for any array module (``xp``): NumPy at inference (``kinema synth``
needs no JAX), ``jax.numpy`` in training, where ``drop`` applies dropout to each layer's input.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .phase import CONTROL_POINTS, catmull_rom

LAYERS = 3


def parameter_names() -> list[str]:
    """``w0, b0, w1, b1, w2, b2``."""
    return [f"{kind}{i}" for i in range(LAYERS) for kind in ("w", "b")]


def initial_parameters(inputs: int, hidden: int, outputs: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Control points drawn uniformly within ``sqrt(6 / (fan_in + fan_out))`` (Glorot, as the paper's
    code), each control point on its own; biases zero. Float32."""
    rng = np.random.default_rng(seed)
    sizes = [inputs, hidden, hidden, outputs]
    out = {}
    for i in range(LAYERS):
        bound = np.sqrt(6.0 / (sizes[i] + sizes[i + 1]))
        out[f"w{i}"] = rng.uniform(-bound, bound, (CONTROL_POINTS, sizes[i + 1], sizes[i])).astype(np.float32)
        out[f"b{i}"] = np.zeros((CONTROL_POINTS, sizes[i + 1]), np.float32)
    return out


def elu(x: Any, xp: Any = np) -> Any:
    """The exponential linear unit: ``x`` above 0, ``exp(x) - 1`` below."""
    return xp.where(x > 0, x, xp.expm1(xp.minimum(x, 0)))


def forward(
    params: Mapping[str, Any],
    x: Any,
    phase: Any,
    xp: Any = np,
    drop: Callable[[int, Any], Any] | None = None,
) -> Any:
    """Normalised outputs ``(N, Dout)`` of normalised inputs ``x (N, Din)`` at phases ``(N,)`` (radians);
    ``drop(layer, h)`` (training) drops out each layer's input."""
    shares = catmull_rom(phase, xp)[..., None]  # (N, 4, 1)
    h = x
    for i in range(LAYERS):
        if drop is not None:
            h = drop(i, h)
        w, b = params[f"w{i}"], params[f"b{i}"]
        points, out, inp = w.shape
        y = (h @ w.reshape(points * out, inp).T).reshape(h.shape[0], points, out) + b
        h = (shares * y).sum(axis=1)
        if i < LAYERS - 1:
            h = elu(h, xp)
    return h
