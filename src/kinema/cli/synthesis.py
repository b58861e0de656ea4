"""``kinema synth``, ``kinema graph build|walk|path`` and ``kinema play``: data-driven character animation.

The library is :mod:`kinema.synthesis`; these are thin wrappers that read clips, build or load a
database or a graph, and write BVH and JSON reports. ``play`` opens the viewer (the ``view``
extra), imported only when it runs.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

from ..body.ground import from_ground_coordinates, ground_axes
from ..motion import Motion
from .options import (
    CommandError,
    add_bvh_output_options,
    add_command,
    add_fps_option,
    add_group,
    add_read_options,
    add_report_option,
    add_retarget_options,
    add_roles_option,
    add_seed_option,
    add_size_option,
    add_up_option,
    add_window_seconds_option,
    check_output,
    given_roles,
    load,
    positive,
    read_number_rows,
    reading,
    retarget_map,
    write_motion,
    write_report,
    writing,
    written,
)


# -- shared pieces -----------------------------------------------------------------------------------
def _add_db_options(p: argparse.ArgumentParser, *, db: bool = True, required: bool = True) -> None:
    """How clips make a database; ``db``: they are given by ``--db`` (else by the command's own argument),
    ``required``: always (else the command checks)."""
    if db:
        p.add_argument(
            "--db",
            nargs="+",
            required=required,
            metavar="CLIP",
            help="BVH clips of one skeleton (of several, with --skeleton), or a saved .npz",
        )
    p.add_argument(
        "--skeleton",
        default=None,
        metavar="TARGET.bvh",
        help="retarget the clips of other skeletons onto TARGET's first (humanoids; kinema retarget)",
    )
    add_retarget_options(p)
    p.add_argument("--mirror", action="store_true", help="add each clip's mirror image to the database")
    add_fps_option(p, "resample every clip to this rate (default: the first clip's)")
    add_roles_option(p)
    add_up_option(p)
    add_read_options(p)


def _add_threshold_option(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--threshold", type=positive, default=0.07, metavar="M", help=f"{what} (m; default 0.07)")


def _database(paths: list[str], args: argparse.Namespace, *, require_future: bool = True):  # noqa: ANN202
    """A database from BVH clips, or the one a ``.npz`` holds."""
    from ..synthesis.database import build_database, read_database

    if len(paths) == 1 and paths[0].lower().endswith(".npz"):
        if args.skeleton:
            raise CommandError(f"--skeleton retargets BVH clips: {paths[0]} is a saved database, on its skeleton")
        with reading(paths[0]):
            return read_database(paths[0])
    if any(p.lower().endswith(".npz") for p in paths):
        raise CommandError("give BVH clips, or one saved database (.npz), not both")
    target = None
    if args.skeleton:
        from ..retargeting import Retargeter

        target = Retargeter(load(args.skeleton, args), retarget_map(args), target_frame=args.target_frame)
    elif args.map is not None or args.target_frame is not None:
        raise CommandError("--map and --target-frame are about retargeting: give --skeleton TARGET.bvh too")
    clips = [load(p, args) for p in paths]
    return build_database(
        clips,
        [os.path.basename(p) for p in paths],
        mirror=args.mirror,
        fps=args.fps,
        joints=given_roles(args),
        up=args.up,
        require_future=require_future,
        skeleton=target,
    )


def _ground_point(vector: np.ndarray, up) -> np.ndarray:  # noqa: ANN001
    """Ground components (X, Y, Z order, as control files give them) as (forward, left) of the synthesis."""
    forward, left = ground_axes(up)
    v = from_ground_coordinates(np.asarray(vector, dtype=np.float64), up)
    return np.stack([v @ forward, v @ left], axis=-1)


# -- kinema synth ----------------------------------------------------------------------------------------
def cmd_synth(args: argparse.Namespace) -> int:
    from ..synthesis import controller
    from ..synthesis.control import read_control
    from ..synthesis.database import write_database

    check_output(args.output, args.report, args.save_db)
    with reading(args.control):
        control = read_control(args.control)
    if args.method == "pfnn":
        out = _synth_pfnn(control, args)
        _said(out)
        return 0
    if args.model is not None:
        raise CommandError("--model is the network of --method pfnn (matching and graph read --db)")
    if not args.db:
        raise CommandError(f"--method {args.method} needs the clips: --db CLIP ...")
    db = _database(args.db, args, require_future=args.method == "matching")
    if args.save_db:
        with writing(args.save_db):
            write_database(db, args.save_db)
        written(args.save_db, f" ({db.num_rows} rows)")
    if args.method == "matching":
        result = controller.synthesize(db, control, foot_lock=args.foot_lock)
        motion, out = result.motion, result.summary(frames=args.report is not None)
    else:
        motion, out = _synth_graph(db, control, args)
    write_motion(motion, args)
    write_report(args.report, out)
    _said(out)
    return 0


def _synth_pfnn(control, args: argparse.Namespace) -> dict:  # noqa: ANN001
    """Drive a trained phase-functioned network (``--model``) by the control; write the motion and report."""
    from ..learn.model import read_model
    from ..learn.runtime import synthesize

    if args.model is None:
        raise CommandError("--method pfnn needs a trained network: --model MODEL.npz (kinema learn pfnn)")
    if args.db or args.save_db:
        raise CommandError("--method pfnn reads its network from --model: not --db or --save-db")
    with reading(args.model):
        model = read_model(args.model)
    result = synthesize(model, control, foot_lock=args.foot_lock)
    out = result.summary(frames=args.report is not None)
    write_motion(result.motion, args)
    write_report(args.report, out)
    return out


def _said(out: dict) -> None:
    """The one line ``kinema synth`` ends with: median errors, foot skating, standing jitter."""
    jitter = out["idle_jitter_m_per_s"]
    still = "" if jitter["result"] is None else f"; standing, joints at {jitter['result']:.3f} m/s (p95)"
    print(
        f"median errors after {out['response_time_s']:g} s: velocity {out['velocity_error_m_per_s']['median']:.3f} "
        f"m/s, facing {out['facing_error_deg']['median']:.1f} deg; foot skating "
        f"{100 * out['skating_ratio']['result']:.1f}% (database {100 * out['skating_ratio']['database']:.1f}%){still}",
        file=sys.stderr,
    )


def _synth_graph(db, control, args: argparse.Namespace) -> tuple[Motion, dict]:  # noqa: ANN001
    """Follow the control's path (its desired velocities, integrated, in time) through a motion graph."""
    from ..synthesis import graph
    from ..synthesis.control import sample_control
    from ..synthesis.report import Synthesis

    g = graph.build_graph(db, threshold=args.threshold)
    control, velocity, facing = sample_control(control, db)
    frames = len(facing)
    path = np.cumsum(_ground_point(velocity, db.up), axis=0) * db.frame_time
    path = np.concatenate([np.zeros((1, 2)), path[:-1]])
    heading = math.radians(float(facing[0]))
    walk = g.follow(graph.on_time(path), frames, heading=heading)
    motion = g.motion(walk, place=np.zeros(3), heading=heading)
    out = Synthesis(db, control, motion, g.rows(walk), method="graph").summary(frames=args.report is not None)
    if walk.search_ms:
        ms = np.array(walk.search_ms)
        out["search_ms"] = {"count": len(ms), "median": float(np.median(ms)), "max": float(ms.max())}
    out["graph"] = {"transitions": g.num_transitions, "threshold_m": g.threshold}
    return motion, out


# -- kinema graph --------------------------------------------------------------------------------------
def _load_graph(path: str):  # noqa: ANN202
    from ..synthesis.graph import read_graph

    with reading(path):
        return read_graph(path)


def cmd_graph_build(args: argparse.Namespace) -> int:
    from ..synthesis.graph import build_graph, write_graph

    check_output(args.output)
    db = _database(args.clips, args, require_future=False)
    g = build_graph(db, window=args.window, threshold=args.threshold)
    with writing(args.output):
        write_graph(g, args.output)
    kept = int(g.keep.sum())
    written(
        args.output,
        f": {g.num_transitions} transitions (of {g.candidates} under {g.threshold:g} m), "
        f"{kept} of {db.num_rows} frames in the largest strongly connected component",
    )
    return 0


def _graph_report(g, walk, motion: Motion) -> dict:  # noqa: ANN001
    """A walk's summary (the shape of :meth:`kinema.synthesis.Synthesis.summary`): transitions, root jumps,
    foot skating, planning time; ``per_frame`` the clip and frame each frame plays."""
    from ..ik.metrics import skating_ratio
    from ..synthesis import metrics

    db = g.db
    pos = motion.world().positions
    where = [db.where(int(r)) for r in g.rows(walk)]
    jumps = metrics.root_jumps(pos[:, db.joints.hips], db.metres_per_unit)
    feet = [db.skeleton.names[j] for j in db.joints.contacts]
    out = {
        "frames": int(motion.num_frames),
        "fps": float(motion.fps),
        "transitions_taken": len(walk.transitions),
        "graph_transitions": g.num_transitions,
        "root_jump_max_m": float(jumps.max(initial=0.0)),
        "skating_ratio": {
            "result": skating_ratio(motion, feet, up=db.up, metres_per_unit=db.metres_per_unit, ground=db.floor),
            "database": db.skating,
        },
    }
    if walk.search_ms:
        out["search_ms"] = {"median": float(np.median(walk.search_ms)), "max": float(max(walk.search_ms))}
    out["per_frame"] = {"clip": [w[0] for w in where], "clip_frame": [w[1] for w in where]}
    return out


def cmd_graph_walk(args: argparse.Namespace) -> int:
    check_output(args.output, args.report)
    g = _load_graph(args.graph)
    walk = g.random_walk(max(int(round(args.seconds * g.db.fps)), 1), seed=args.seed)
    motion = g.motion(walk)
    write_motion(motion, args)
    write_report(args.report, _graph_report(g, walk, motion))
    return 0


def read_path(path: str) -> np.ndarray:
    """A ``path.csv``: one ``a,b`` row per point, metres along the ground's two axes (X, Y, Z order);
    a first row that is not numbers is a header."""
    points = read_number_rows(path, 2, "two numbers a,b (metres along the ground)")
    if len(points) < 2:
        raise CommandError(f"{path}: a path needs two points or more, found {len(points)}")
    return points


def cmd_graph_path(args: argparse.Namespace) -> int:
    from ..synthesis import graph

    check_output(args.output, args.report)
    points = read_path(args.path)
    g = _load_graph(args.graph)
    db = g.db
    local = _ground_point(points - points[0], db.up)
    speed = args.speed or graph.typical_speed(db)
    length = graph.path_length(local)
    if length <= 0:
        raise CommandError(f"{args.path}: the path has no length")
    frames = max(int(math.ceil(length / speed * db.fps)), 1)
    first = local[np.argmax(np.linalg.norm(local, axis=1) > 1e-9)]
    heading = math.atan2(first[1], first[0])
    walk = g.follow(graph.along_path(local, speed, db.fps), frames, heading=heading, horizon=args.horizon)
    start = from_ground_coordinates(points[0], db.up) / db.metres_per_unit
    motion = g.motion(walk, place=start, heading=heading)
    write_motion(motion, args)
    out = _graph_report(g, walk, motion)
    out["path"] = {"length_m": length, "speed_m_per_s": speed}
    write_report(args.report, out)
    return 0


# -- kinema play ---------------------------------------------------------------------------------------
def cmd_play(args: argparse.Namespace) -> int:
    from .view import _need_extra

    _need_extra()
    if (args.db is None) == (args.model is None):
        raise CommandError("play steers motion matching over --db CLIPS, or a trained network: --model MODEL.npz")
    if args.model is not None:
        from ..learn.model import read_model
        from ..learn.runtime import PFNNController

        with reading(args.model):
            source = PFNNController(read_model(args.model))
    else:
        source = _database(args.db, args)
    from ..viewer.play import PlayState
    from ..viewer.play_app import PlayApp

    state = PlayState(source, run_speed=args.run_speed, walk_speed=args.walk_speed, size=args.size, mode=args.mode)
    app = PlayApp(state, size=args.size)
    began = time.perf_counter()
    app.run(max_seconds=args.seconds)
    seconds = max(time.perf_counter() - began, 1e-9)
    x, _, z = state.standing()
    print(
        f"played {state.frames} frames ({state.frames / seconds:.0f} per second), drew {app.frames} "
        f"({app.frames / seconds:.0f} per second); the character stands at x {x:.2f} m, z {z:.2f} m (display)",
        file=sys.stderr,
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``synth``, ``graph`` and ``play`` to the ``kinema`` command's subparsers."""
    from .view import MODES

    p = add_command(
        sub,
        "synth",
        cmd_synth,
        "make new motion that follows a scripted control (motion matching or a motion graph)",
        "Motion matching (or a motion-graph walk) over a database of clips of one skeleton (--skeleton "
        "retargets clips of other skeletons onto one), "
        "steered by a control file: piecewise-constant desired ground velocity (m/s) and facing (degrees),\n"
        '  {"duration": 30, "keys": [{"time": 0, "velocity": [0.0, 1.2], "facing": 0}, ...]}',
        examples=(
            "kinema synth --db idle.bvh walk.bvh turn.bvh --mirror --control walk.json -o out.bvh --report report.json",
        ),
    )
    _add_db_options(p, required=False)
    p.add_argument("--control", required=True, metavar="CONTROL.json", help="the scripted input")
    add_bvh_output_options(p)
    add_report_option(p, "per-frame desired and actual motion, errors")
    p.add_argument("--method", choices=("matching", "graph", "pfnn"), default="matching")
    p.add_argument("--model", default=None, metavar="MODEL.npz", help="pfnn: the trained network (kinema learn pfnn)")
    _add_threshold_option(p, "graph: transition threshold")
    p.add_argument("--save-db", default=None, metavar="DB.npz", help="also save the matching database")
    p.add_argument(
        "--foot-lock",
        action="store_true",
        help="matching, pfnn: hold the feet still during their contacts afterwards (kinema.ik.foot_lock; pfnn: "
        "the contacts the network gives)",
    )

    ops = add_group(
        sub,
        "graph",
        "motion graphs: build one from clips, walk it at random, follow a path",
        "Motion graphs (Kovar, Gleicher and Pighin 2002) over clips of one skeleton.",
        examples=(
            "kinema graph build walk.bvh -o graph.npz",
            "kinema graph walk graph.npz --seconds 60 -o walk.bvh --seed 3",
            "kinema graph path graph.npz --path path.csv -o path.bvh",
        ),
    )
    b = add_command(ops, "build", cmd_graph_build, "find transitions between clips and save the graph")
    b.add_argument("clips", nargs="+", metavar="CLIP.bvh")
    b.add_argument("-o", "--output", required=True, metavar="GRAPH.npz")
    _add_threshold_option(b, "largest RMS point distance")
    b.add_argument("--window", type=positive, default=1 / 3, metavar="S", help="seconds blended at a transition")
    _add_db_options(b, db=False)
    walked = "the transitions taken, root jumps, foot skating and each frame's clip"
    w = add_command(ops, "walk", cmd_graph_walk, "a random walk through a graph")
    w.add_argument("graph", metavar="GRAPH.npz")
    w.add_argument("--seconds", type=positive, required=True, metavar="S", help="length of the walk")
    add_seed_option(w, "the walk's random choices are drawn from")
    add_bvh_output_options(w)
    add_report_option(w, walked)
    f = add_command(ops, "path", cmd_graph_path, "the walk whose root stays closest to a path on the ground")
    f.add_argument("graph", metavar="GRAPH.npz")
    f.add_argument(
        "--path", required=True, metavar="PATH.csv", help="rows a,b: metres along the ground (X, Y, Z order)"
    )
    f.add_argument("--speed", type=positive, default=None, metavar="M/S", help="default: the clips' median speed")
    f.add_argument("--horizon", type=positive, default=2.0, metavar="S", help="seconds searched ahead")
    add_bvh_output_options(f)
    add_report_option(f, walked)

    p = add_command(
        sub,
        "play",
        cmd_play,
        "steer a character in a window: motion matching or a trained network live",
        "A window in which the character walks where you steer: W A S D or the arrows "
        "(relative to the camera), Shift to run, a gamepad's left stick; the camera follows. "
        "Motion matching over --db, or a phase-functioned network (--model, kinema learn pfnn). "
        "I shows matching's feature vectors; ? lists the keys.",
        examples=(
            "kinema play --db idle.bvh walk.bvh turn_left.bvh turn_right.bvh --mirror",
            "kinema play --model pfnn.npz",
        ),
    )
    _add_db_options(p, required=False)
    p.add_argument("--model", default=None, metavar="MODEL.npz", help="a trained network (kinema learn pfnn)")
    p.add_argument("--walk-speed", type=positive, default=None, metavar="M/S", help="default: the clips' median speed")
    p.add_argument("--run-speed", type=positive, default=None, metavar="M/S", help="default: the clips' top speed")
    add_size_option(p, "window size")
    p.add_argument(
        "--mode",
        choices=MODES,
        default="boxes",
        help="drawing mode at start (keys 1/2/3; default boxes: capsules' soft shadow costs a software "
        "renderer half its frame rate)",
    )
    add_window_seconds_option(p)
