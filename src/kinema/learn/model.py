"""A trained phase-functioned network as one ``.npz``: weights, normalisation, skeleton, roles, settings.

People share models, so a model file is plain arrays and JSON metadata, read with
``allow_pickle=False``: loading one never runs code. It holds what synthesis needs without the
clips: the network's control points (``net_w0`` ... ``net_b2``, float32), the per-feature
normalisation, the skeleton (:func:`kinema.synthesis.database.skeleton_arrays`) with the channel
values of a reference frame (the Euler branch output motions start on), the body roles the data
was made with, the frame rate, up axis and unit, the training settings and history, and the
database's own measures (floor, foot skating, peak joint speeds, slowest frames) that
synthesis reports compare against. Written whole or not at all; a file that is not a model, or a
damaged one, is one :class:`~kinema.errors.LearnError` line naming it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import LearnError, SynthesisError
from ..figure import UpAxis
from ..motion import Motion
from ..skeleton import Skeleton
from ..synthesis.database import Clip, read_archive, skeleton_arrays, skeleton_from_arrays, write_archive
from ..synthesis.features import ROLES, SMOOTHING, Joints
from . import network
from .data import FUTURE, SAMPLE_TIME, TRAJECTORY, Normalization, input_layout, output_layout

FORMAT = "kinema-pfnn-model"
VERSION = 1
_NORM = ("x_mean", "x_std", "y_mean", "y_std")


@dataclass(eq=False)
class Model:
    """A phase-functioned network and what it was trained on (see the module's description).

    ``params``: control points ``w{i} (4, out, in)``, ``b{i} (4, out)``; ``norm``: the inputs' and
    outputs' statistics; ``roles``: role -> joint name; ``history (E, 3)``: seconds since training
    began, training loss and validation loss after each epoch (normalised mean squared error);
    ``start_pose (6J,)``: the joint positions and velocities (the input's pose columns) of the training
    row whose ground frame moves slowest, and ``start_phase`` its phase: where a runtime starts (None:
    the inputs' mean pose, standing still); ``settings``: how it was trained; ``stats``: the database's
    measures (``floor``, ``skating``, ``slowest_speed``, ``clips``, ``rows``, ``fps``, ``smoothing``, and the
    clips' ``walk_speed`` and ``run_speed``, m/s) and ``peak_speed (J,)`` (m/s). A model is what a synthesis
    report measures against (:class:`kinema.synthesis.report.Reference`), as a database is: every frame's
    "row" is the network's (:meth:`where`: ``pfnn``, -1).
    """

    params: dict[str, np.ndarray]
    norm: Normalization
    skeleton: Skeleton
    roles: dict[str, str]
    up: UpAxis
    metres_per_unit: float
    frame_time: float
    offset_rule: str
    reference: np.ndarray
    peak_speed: np.ndarray
    start_pose: np.ndarray | None = None
    start_phase: float = 0.0
    history: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    settings: dict[str, Any] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def of_database(cls, db: Any, params: dict[str, np.ndarray], norm: Normalization, **rest: Any) -> Model:
        """A model of ``params`` and ``norm`` for a matching database's clips: its skeleton, roles, ground,
        rate and the measures a synthesis report compares against, taken from ``db``; ``rest`` the others."""
        stats = {
            "floor": float(db.floor),
            "skating": float(db.skating),
            "slowest_speed": float(db.slowest_speed),
            "clips": [c.label for c in db.clips],
            "rows": int(db.num_rows),
            "fps": float(db.fps),
            "smoothing": float(db.smoothing),
            **dict(zip(("walk_speed", "run_speed"), db.typical_speeds())),
        }
        return cls(
            params=params,
            norm=norm,
            skeleton=db.skeleton,
            roles=db.joints.names(db.skeleton),
            up=db.up,
            metres_per_unit=db.metres_per_unit,
            frame_time=db.frame_time,
            offset_rule=db.offset_rule,
            reference=np.asarray(db.reference, np.float64),
            peak_speed=np.asarray(db.peak_speed, np.float64),
            stats=stats,
            **rest,
        )

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    # -- what a synthesis report measures against (kinema.synthesis.report.Reference) ----------------
    @property
    def joints(self) -> Joints:
        """The feature joints (indices) of :attr:`roles`."""
        names = self.skeleton.names
        return Joints(**{r: names.index(self.roles[r]) if r in self.roles else -1 for r in ROLES})

    @property
    def floor(self) -> float:
        return float(self.stats["floor"])

    @property
    def skating(self) -> float:
        return float(self.stats["skating"])

    @property
    def slowest_speed(self) -> float:
        return float(self.stats["slowest_speed"])

    @property
    def smoothing(self) -> float:
        return float(self.stats.get("smoothing", SMOOTHING))

    @property
    def clips(self) -> tuple[Clip, ...]:
        return tuple(Clip(str(c)) for c in self.stats.get("clips", []))

    @property
    def num_rows(self) -> int:
        return int(self.stats.get("rows", 0))

    def where(self, row: int) -> tuple[str, int]:
        return "pfnn", -1

    def typical_speeds(self) -> tuple[float, float]:
        """The clips' walk and run (m/s, :meth:`kinema.synthesis.Database.typical_speeds`)."""
        walk = float(self.stats.get("walk_speed", 1.0))
        return walk, float(self.stats.get("run_speed", walk))

    @property
    def hidden(self) -> int:
        return int(self.params["w0"].shape[1])

    @property
    def input_layout(self) -> dict[str, int]:
        return input_layout(self.skeleton.num_joints)

    @property
    def output_layout(self) -> dict[str, int]:
        return output_layout(self.skeleton.num_joints)

    @property
    def num_parameters(self) -> int:
        return int(sum(p.size for p in self.params.values()))

    @property
    def template(self) -> Motion:
        """A one-frame motion of the model's skeleton: what output motions are encoded like."""
        return Motion(self.skeleton, self.reference[None], self.frame_time, offset_rule=self.offset_rule)

    def predict(self, x: np.ndarray, phase: np.ndarray | float) -> np.ndarray:
        """Raw outputs ``(N, Dout)`` of raw inputs ``x (N, Din)`` (or one ``(Din,)``) at phases (radians): NumPy."""
        one = np.ndim(x) == 1
        xs = np.atleast_2d(np.asarray(x, dtype=np.float64))
        n = self.norm
        p = np.broadcast_to(np.asarray(phase, dtype=np.float64), (len(xs),))
        out = network.forward(self.params, ((xs - n.x_mean) / n.x_std).astype(np.float32), p)
        y = out * n.y_std + n.y_mean
        return y[0] if one else y


def write_model(model: Model, path: str | os.PathLike) -> None:
    """Write a model to one ``.npz`` (no pickles; written whole or not at all)."""
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "joints": model.roles,
        "up": model.up.name,
        "metres_per_unit": model.metres_per_unit,
        "frame_time": model.frame_time,
        "offset_rule": model.offset_rule,
        "trajectory": TRAJECTORY.tolist(),
        "future": FUTURE.tolist(),
        "sample_time": SAMPLE_TIME,
        "settings": model.settings,
        "stats": model.stats,
    }
    arrays = {f"net_{k}": np.asarray(v, np.float32) for k, v in model.params.items()}
    arrays.update({k: np.asarray(getattr(model.norm, k), np.float64) for k in _NORM})
    arrays.update(reference=model.reference, peak_speed=model.peak_speed, history=model.history)
    if model.start_pose is not None:
        arrays.update(start_pose=np.asarray(model.start_pose, np.float64))
    arrays.update(start_phase=np.asarray(model.start_phase, np.float64))
    write_archive(path, meta, {**arrays, **skeleton_arrays(model.skeleton)})


def read_model(path: str | os.PathLike) -> Model:
    """A model :func:`write_model` wrote; anything else (another file, a damaged one) is a :class:`LearnError`."""
    name = os.fspath(path)
    try:
        meta, arrays = read_archive(name, FORMAT, VERSION, "PFNN model")
    except SynthesisError as exc:
        raise LearnError(str(exc)) from None
    try:
        skeleton = skeleton_from_arrays(arrays)
        params = {k: np.asarray(arrays[f"net_{k}"], np.float32) for k in network.parameter_names()}
        norm = Normalization(*(np.asarray(arrays[k], np.float64) for k in _NORM))
        model = Model(
            params=params,
            norm=norm,
            skeleton=skeleton,
            roles={str(k): str(v) for k, v in dict(meta["joints"]).items()},
            up=UpAxis.parse(meta["up"]),
            metres_per_unit=float(meta["metres_per_unit"]),
            frame_time=float(meta["frame_time"]),
            offset_rule=str(meta["offset_rule"]),
            reference=np.asarray(arrays["reference"], np.float64),
            peak_speed=np.asarray(arrays["peak_speed"], np.float64),
            start_pose=np.asarray(arrays["start_pose"], np.float64) if "start_pose" in arrays else None,
            start_phase=float(arrays["start_phase"]),
            history=np.asarray(arrays["history"], np.float64).reshape(-1, 3),
            settings=dict(meta.get("settings", {})),
            stats=dict(meta.get("stats", {})),
        )
        same = meta["trajectory"] == TRAJECTORY.tolist() and meta["future"] == FUTURE.tolist()
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise LearnError(f"{name}: a damaged PFNN model ({type(exc).__name__}: {exc})".replace("\n", " ")) from None
    if not same:
        raise LearnError(f"{name}: a PFNN model with another trajectory layout than this kinema's")
    _check_shapes(model, name)
    return model


def _check_shapes(model: Model, name: str) -> None:
    """Every array the size the skeleton and layers say; a :class:`LearnError` naming the first that is not."""
    din, dout = sum(model.input_layout.values()), sum(model.output_layout.values())
    h = model.hidden
    sizes = [din, h, h, dout]
    want = {f"w{i}": (4, sizes[i + 1], sizes[i]) for i in range(network.LAYERS)}
    want.update({f"b{i}": (4, sizes[i + 1]) for i in range(network.LAYERS)})
    shapes = {k: v.shape for k, v in model.params.items()}
    shapes.update(x_mean=model.norm.x_mean.shape, x_std=model.norm.x_std.shape)
    shapes.update(y_mean=model.norm.y_mean.shape, y_std=model.norm.y_std.shape)
    shapes.update(peak_speed=model.peak_speed.shape, reference=model.reference.shape)
    want.update(x_mean=(din,), x_std=(din,), y_mean=(dout,), y_std=(dout,))
    want.update(peak_speed=(model.skeleton.num_joints,), reference=(model.skeleton.num_channels,))
    if model.start_pose is not None:
        shapes.update(start_pose=model.start_pose.shape)
        want.update(start_pose=(6 * model.skeleton.num_joints,))
    for key, shape in want.items():
        if tuple(shapes[key]) != shape:
            raise LearnError(f"{name}: a damaged PFNN model ({key} is {tuple(shapes[key])}, expected {shape})")
    for key, value in {**model.params, "x_std": model.norm.x_std, "y_std": model.norm.y_std}.items():
        if not np.isfinite(value).all():
            raise LearnError(f"{name}: a damaged PFNN model ({key} is not finite)")
    if not (model.norm.x_std > 0).all():
        raise LearnError(f"{name}: a damaged PFNN model (x_std is not positive)")
