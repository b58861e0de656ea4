"""``kinema physics export|check|track|replay|train|imitate``: BVH skeletons as simulated characters (the
``physics`` extra).

``export`` writes MJCF or URDF text (and ``--motion`` the clip's qpos) without MuJoCo; ``check``,
``track`` and ``replay`` run MuJoCo, which :mod:`kinema.physics` imports when they start, so a
missing extra is one line. ``train`` learns a DeepMimic policy by PPO (:mod:`kinema.learn.ppo`,
the ``learn`` extra) and ``imitate`` runs one (NumPy only), or none: PD toward the reference.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

import numpy as np

from .._blocks import available_cpus
from ..errors import PhysicsError
from ..motion import Motion
from ..physics import (
    Character,
    ControlRecord,
    Push,
    Tracking,
    build_character,
    build_model,
    plausibility,
    track,
    write_mjcf,
    write_qpos,
    write_urdf,
)
from .options import (
    CommandError,
    add_bvh_output_options,
    add_command,
    add_ground_option,
    add_group,
    add_json_option,
    add_metres_per_unit_option,
    add_read_options,
    add_report_option,
    add_seed_option,
    add_up_option,
    check_output,
    count,
    floats,
    load,
    non_negative,
    number,
    positive,
    reading,
    workers,
    write_motion,
    write_report,
    writing,
    written,
)
from .progress import Progress

IMITATION_GAIN_HZ = 5.0  # the PD gains' frequency for train and imitate (ImitationEnv's default)
# seconds a training episode may run on past the segment's end, the reference holding its last frame (and the
# phase at 1). None by default: 2 s made the judged policies no better (README, "Three changes tried")
IMITATION_HOLD_SECONDS = 0.0
IMITATION_TERMINATION_DISTANCE = 0.4  # metres (ImitationEnv's default, TERMINATION_DISTANCE)


def _add_model_options(p: argparse.ArgumentParser, gain_hz: float = 10.0) -> None:
    add_up_option(p)
    add_metres_per_unit_option(p)
    p.add_argument("--mass", type=positive, default=70.0, metavar="KG", help="total body mass (default 70 kg)")
    p.add_argument(
        "--body",
        choices=("male", "female"),
        default="male",
        help="de Leva's (1996) segment table to take masses from (default male)",
    )
    add_ground_option(p)
    p.add_argument(
        "--torque-scale",
        type=positive,
        default=1.0,
        metavar="X",
        help="motor limits X times human scale (DeepMimic's humanoid scaled by mass: hips 311 N m at 70 kg; default 1)",
    )
    p.add_argument(
        "--gain-hz",
        type=positive,
        default=gain_hz,
        metavar="F",
        help=f"natural frequency of the PD gains, kp = I (2 pi F)^2 (default {gain_hz:g})",
    )
    add_read_options(p)


def _character(motion: Motion, args: argparse.Namespace, **extra: Any) -> Character:
    return build_character(
        motion,
        up=args.up,
        metres_per_unit=args.metres_per_unit,
        total_mass=args.mass,
        table=args.body,
        ground=args.ground,
        frequency=args.gain_hz,
        torque_scale=args.torque_scale,
        name=os.path.splitext(os.path.basename(args.file))[0] or "character",
        **extra,
    )


def _prepared(args: argparse.Namespace, frames: int, work: str) -> tuple[Motion, Character, Any]:
    """The clip, its character and the compiled model, for a command that needs ``frames`` frames."""
    motion = load(args.file, args)
    if motion.num_frames < frames:
        raise CommandError(f"{args.file}: {work} needs {frames} frames or more, the file has {motion.num_frames}")
    character = _character(motion, args)
    return motion, character, build_model(character)


def cmd_export(args: argparse.Namespace) -> int:
    check_output(args.output, args.motion)
    motion = load(args.file, args)
    character = _character(motion, args, limits=args.limits)
    with writing(args.output):
        (write_urdf if args.urdf else write_mjcf)(character, args.output)
    kind = "URDF" if args.urdf else "MJCF"
    written(
        args.output,
        f" ({kind}: {character.skeleton.num_joints} bodies, {len(character.dofs)} hinge and slide "
        f"joints, {character.total_mass:g} kg, {character.height:.2f} m; up {character.up.name} turned to +Z, "
        f"{character.metres_per_unit:.4g} m per unit)",
    )
    if args.motion:
        with writing(args.motion):
            qpos = write_qpos(character, motion, args.motion)
        written(args.motion, f" (qpos {qpos.shape[0]} x {qpos.shape[1]} at {motion.fps:g} fps)")
    return 0


def _print_check(summary: dict, path: str) -> None:
    f, t = summary["residual_force_bw"], summary["residual_torque_bw_m"]
    print(
        f"{os.path.basename(path)}: {summary['frames']} frames at {summary['fps']:g} fps, "
        f"{summary['body_mass_kg']:g} kg, {summary['height_m']:.2f} m tall "
        f"({summary['metres_per_unit']:.4g} m per unit, up {summary['up_axis']})"
    )

    def at(stat: dict) -> str:
        return "" if stat["peak_frame"] is None else f" at frame {stat['peak_frame']} ({stat['peak_time']:.2f} s)"

    print(f"root residual force:  mean {f['mean']:.3f}, peak {f['peak']:.3f} body weights{at(f)}")
    print(f"root residual torque: mean {t['mean']:.3f}, peak {t['peak']:.3f} body weight x metres{at(t)}")
    print(f"ground contact: {summary['contact_frames']} of {summary['frames']} frames")
    torques, typical = summary["joint_torque_peak_nm"], summary["joint_torque_p99_nm"]
    if torques:
        top = sorted(torques.items(), key=lambda kv: -kv[1])
        listed = ", ".join(f"{n} {v:.0f} ({typical[n]:.0f})" for n, v in top)
        print(f"joint torques, peak (99th percentile), N m: {listed}")
    forces = summary["joint_force_peak_n"]
    if forces:
        print("peak slide-joint forces (N): " + ", ".join(f"{n} {v:.0f}" for n, v in sorted(forces.items())))
    print(
        f"feet below the ground (deeper than {summary['tolerance_m'] * 100:g} cm): "
        f"{summary['feet_below_ground_frames']} frames, deepest {summary['deepest_foot_m'] * 100:.1f} cm"
    )
    s = summary["foot_skating"]
    if s is None:
        print("foot skating: no feet found by name")
    else:
        print(
            f"foot skating ({', '.join(s['feet'])}; kinema.ik.metrics): ratio {s['skating_ratio']:.3f}, "
            f"height-weighted {s['height_weighted_skate_m_s'] * 100:.2f} cm/s"
        )
    print(f"inverse dynamics: {summary['seconds']:.2f} s")


def cmd_check(args: argparse.Namespace) -> int:
    check_output(args.report)
    motion, character, model = _prepared(args, 3, "inverse dynamics")
    result = plausibility(character, motion, model=model, cutoff=None if args.cutoff == 0 else args.cutoff)
    summary = result.summary(frames=args.frames)
    summary["file"] = os.path.basename(args.file)
    if args.report:
        write_report(args.report, result.summary(frames=True) | {"file": summary["file"]})
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        _print_check(summary, args.file)
    return 0


def _pushes(texts: list[str] | None) -> list[Push]:
    out = []
    for text in texts or []:
        when, _, force = text.partition(":")
        try:
            t = float(when)
            f = floats(force, 3)
        except (ValueError, argparse.ArgumentTypeError):
            raise CommandError(
                f"--push {text!r}: expected T:FX,FY,FZ (seconds, then newtons in the file's axes)"
            ) from None
        if not (np.isfinite(t) and t >= 0 and np.all(np.isfinite(f))):
            raise CommandError(f"--push {text!r}: the time must be 0 or more and the force finite")
        out.append(Push(t, f))
    return out


def _check_controls_path(path: str | None) -> None:
    if path is not None and os.path.splitext(path)[1].lower() != ".npz":
        raise CommandError(f"{path}: expected a control record ending in .npz")


def _save_controls(record: ControlRecord, path: str | None) -> None:
    if path is None:
        return
    with writing(path):
        record.save(path)
    written(path, f" (controls: {record.steps} steps x {record.ctrl.shape[1]} actuators at {1 / record.timestep:g} Hz)")


def cmd_track(args: argparse.Namespace) -> int:
    if os.path.splitext(args.output)[1].lower() != ".bvh":
        raise CommandError(f"{args.output}: expected an output ending in .bvh")
    _check_controls_path(args.save_controls)
    pushes = _pushes(args.push)
    if args.method == "samcon" and (args.assist != "none" or pushes):
        raise CommandError("--method samcon tracks without assistance or pushes: give --assist none")
    if args.save_controls and (args.assist != "none" or pushes):
        raise CommandError(
            "--save-controls needs --assist none and no --push: a replay applies no force but the controls"
        )
    check_output(args.output, args.report, args.save_controls)
    motion, character, model = _prepared(args, 2, "tracking")
    first = int(round(args.start * motion.fps))
    if args.start < 0 or first > motion.num_frames - 2:
        raise CommandError(f"--start {args.start:g}: the clip ends at {motion.duration:.2f} s")
    motion = motion[first:]
    seconds = args.seconds if args.seconds is not None else motion.duration
    if args.method == "samcon":
        summary, result = _samcon(args, character, motion, seconds)
    else:
        result = _stable_pd(args, character, motion, model, seconds, pushes)
        summary = result.summary()
    summary |= {"file": os.path.basename(args.file), "output": os.path.basename(args.output), "start": args.start}
    fell = f"fell at {summary['fall_time']:.2f} s" if summary["fell"] else "did not fall"
    assisted = (
        f"; hand of god mean {summary['assist_force_n']['mean']:.0f} N (peak {summary['assist_force_n']['peak']:.0f}), "
        f"{summary['assist_torque_nm']['mean']:.0f} N m (peak {summary['assist_torque_nm']['peak']:.0f})"
        if args.assist == "root"
        else ""
    )
    sampled = (
        f"; SAMCON {summary['samples']} samples in {summary['segments']} segments, {summary['wall_seconds']:.0f} s "
        f"on {summary['workers']} workers, {summary['fitted_mean_joint_error_cm']:.2f} cm after a rigid fit "
        f"(worst frame {summary['fitted_max_frame_error_cm']:.2f} cm)"
        + (
            f"; from clip frame {summary['skipped_frames']} (the first frames jump: skipped)"
            if summary.get("skipped_frames")
            else ""
        )
        if args.method == "samcon"
        else ""
    )
    write_motion(
        result.motion,
        args,
        f"; {summary['seconds']:.2f} s simulated at {summary['physics_hz']:g} Hz"
        + ("" if args.method == "samcon" else f", {summary['real_time_ratio']:.1f}x real time")
        + f"; mean joint error {summary['mean_joint_error_cm']:.2f} cm, "
        f"root {summary['root_error_cm']['mean']:.2f} cm; {fell}{assisted}{sampled}",
    )
    if result.controls is not None:
        _save_controls(result.controls, args.save_controls)
    write_report(args.report, summary)
    return 0


def _stable_pd(
    args: argparse.Namespace, character: Character, motion: Motion, model: Any, seconds: float, pushes: list[Push]
) -> Tracking:
    bar = Progress(int(round(seconds)), "simulating", unit="s")
    done = [0]

    def tick(simulated: float) -> None:
        if int(simulated) > done[0]:
            bar.update(int(simulated) - done[0])
            done[0] = int(simulated)

    try:
        return track(
            character,
            motion,
            assist=args.assist,
            seconds=seconds,
            pushes=pushes,
            assist_frequency=args.assist_hz,
            model=model,
            progress=tick,
            save_controls=args.save_controls is not None,
        )
    finally:
        bar.close()


def _samcon(args: argparse.Namespace, character: Character, motion: Motion, seconds: float) -> tuple[dict, Tracking]:
    from ..physics.samcon import SEGMENT_SECONDS, samcon

    bar = Progress(int(np.ceil(seconds / SEGMENT_SECONDS - 1e-9)), "SAMCON", unit="segment")

    done = [0]

    def tick(segment: int, segments: int, cost: float) -> None:
        if segment > done[0]:  # SAMCON goes back where it lost the character: the bar shows the furthest
            bar.update(segment - done[0], note=f"cost {cost:.3f}")
            done[0] = segment

    try:
        result = samcon(
            character,
            motion,
            seconds=seconds,
            samples=args.samples,
            workers=available_cpus() if args.workers == "auto" else args.workers,
            seed=args.seed,
            progress=tick,
        )
    finally:
        bar.close()
    return result.summary(), result.tracking


def cmd_replay(args: argparse.Namespace) -> int:
    if os.path.splitext(args.output)[1].lower() != ".bvh":
        raise CommandError(f"{args.output}: expected an output ending in .bvh")
    check_output(args.output, args.report)
    record = ControlRecord.load(args.file)
    replay = record.replay()
    broken = record.check_rules()
    difference = float(np.abs(replay.qpos - record.qpos).max()) if record.steps else 0.0
    motion = record.motion(replay.qpos)
    exact = "exactly" if difference == 0 else f"within {difference:.3g}"
    rules = "obeys every rule of an unassisted run" if not broken else f"breaks {len(broken)} rules"
    write_motion(
        motion,
        args,
        f"; {record.steps} steps replayed ({record.method or 'unknown method'}): reproduces the recorded states "
        f"{exact}; {rules}",
    )
    for line in broken:
        print(f"{args.file}: rule broken: {line}", file=sys.stderr)
    if difference:
        print(f"{args.file}: the replay differs from the recorded states by up to {difference:.3g}", file=sys.stderr)
    c = record.character()
    write_report(
        args.report,
        {
            "file": os.path.basename(args.file),
            "steps": record.steps,
            "timestep": record.timestep,
            "method": record.method,
            "assist": record.assist,
            "max_state_difference": difference,
            "rules_broken": broken,
            "peak_actuator_force": {n: float(v) for n, v in zip(c.dof_names(), replay.actuator_peak)},
            "peak_passive_force": {n: float(v) for n, v in zip(c.dof_names(), replay.passive_peak[c.dof_qvel])},
        },
    )
    return 1 if broken or difference else 0


def _character_options(args: argparse.Namespace) -> dict[str, Any]:
    """:func:`build_character`'s arguments from the model options, for an imitation environment."""
    return {
        "up": args.up,
        "metres_per_unit": args.metres_per_unit,
        "total_mass": args.mass,
        "table": args.body,
        "ground": args.ground,
        "torque_scale": args.torque_scale,
    }


def _segment(motion: Motion, path: str, start: float, end: float | None) -> Motion:
    """The clip's frames from ``start`` to ``end`` seconds, or one line naming the file."""
    from ..physics.imitation import segment

    try:
        return segment(motion, start, end)
    except PhysicsError as exc:
        raise CommandError(f"{path}: {exc}") from None


def cmd_train(args: argparse.Namespace) -> int:
    import functools

    from ..learn.ppo import write_policy
    from ..physics import imitation
    from ..physics.imitation import IMITATION_PPO, ImitationEnv, train_imitation

    check_output(args.output)
    motion = _segment(load(args.file, args), args.file, args.start, args.end)
    length = (motion.num_frames - 1) * motion.frame_time
    make_env = functools.partial(
        ImitationEnv,
        motion,
        seconds=length + args.hold,
        termination_distance=args.termination_distance,
        gain_hz=args.gain_hz,
        character_options=_character_options(args),
    )
    if args.envs > 1:
        make_env().close()  # a clip the environment cannot take is one line here, not a worker's failure
    seconds = args.minutes * 60
    bar = Progress(int(round(seconds)), "training", unit="s")
    shown = [0]
    last: list = []

    def tick(p: Any) -> None:
        last[:] = [p]
        note = (
            f"reward {p.step_reward:.3f}/step, episode {p.episode_length:.0f} steps, "
            f"{p.samples_per_second:.0f} samples/s, {p.samples} samples"
        )
        done = min(int(p.seconds), int(round(seconds)))
        bar.update(done - shown[0], note)
        shown[0] = done

    try:
        policy = train_imitation(make_env, envs=args.envs, seconds=seconds, seed=args.seed, progress=tick)
    finally:
        bar.close()
    policy.meta.update(
        {
            "clip": os.path.basename(args.file),
            "start": float(args.start),
            "phase_seconds": float(length),
            "hold_seconds": float(args.hold),
            "gain_hz": float(args.gain_hz),
            "envs": float(args.envs),
            "seed": float(args.seed),
            "ppo_steps": float(IMITATION_PPO.steps),
            "termination_distance": float(args.termination_distance),
            "select_runs": float(imitation.SELECT_RUNS),
            "select_noise": float(imitation.SELECT_NOISE),
        }
    )
    with writing(args.output):
        write_policy(policy, args.output)
    p = last[0]
    written(
        args.output,
        f" ({p.samples} samples in {p.seconds:.0f} s on {args.envs} environment(s); last update: reward "
        f"{p.step_reward:.3f} per step, episodes of {p.episode_length:.0f} steps; kept the policy after "
        f"{policy.meta['kept_samples']:.0f} samples, return {policy.meta['kept_score']:.2f} from the clip's start"
        f"{f', the mean of {imitation.SELECT_RUNS} runs' if imitation.SELECT_RUNS > 1 else ''})",
    )
    return 0


def cmd_imitate(args: argparse.Namespace) -> int:
    from ..physics.imitation import ImitationEnv, check_policy, imitate

    if os.path.splitext(args.output)[1].lower() != ".bvh":
        raise CommandError(f"{args.output}: expected an output ending in .bvh")
    check_output(args.output, args.report, args.save_controls)
    policy = None
    options: dict[str, Any] = {}
    if args.policy != "none":
        from ..learn.ppo import read_policy

        with reading(args.policy):
            policy = read_policy(args.policy)
        options = {
            "gain_hz": float(policy.meta.get("gain_hz", args.gain_hz)),
            "phase_seconds": float(policy.meta["phase_seconds"]) if "phase_seconds" in policy.meta else None,
        }
    motion = _segment(load(args.file, args), args.file, args.start, args.start + args.seconds)
    options.setdefault("gain_hz", args.gain_hz)
    env = ImitationEnv(
        motion, seconds=args.seconds, random_start=False, character_options=_character_options(args), **options
    )
    if policy is not None:
        check_policy(policy, env, args.policy)  # one line, exit 2
    result = imitate(env, policy, label=os.path.basename(args.policy), velocity_noise=args.perturb, seed=args.seed)
    summary = result.summary() | {"file": os.path.basename(args.file), "output": os.path.basename(args.output)}
    if args.perturb:
        summary |= {"start_velocity_noise": args.perturb, "seed": args.seed}
    if args.save_controls:
        with writing(args.save_controls):
            result.record(env).save(args.save_controls)
        written(args.save_controls, f" ({len(result.ctrl)} physics steps of {env.model.nu} controls)")
    fell = f"fell at {summary['survived_seconds']:.2f} s" if summary["fell"] else "did not fall"
    write_motion(
        result.motion,
        args,
        f"; {summary['seconds']:.2f} s simulated, policy {summary['policy']}; {fell}; mean joint error "
        f"{summary['mean_joint_error_survived_cm']:.1f} cm while up",
    )
    write_report(args.report, summary)
    return 0


def _add_start_option(p: argparse.ArgumentParser, help_text: str) -> None:
    """``--start T``: where in the clip a simulation (or training) starts, in seconds (default 0)."""
    p.add_argument("--start", type=number, default=0.0, metavar="T", help=help_text)


def _add_save_controls_option(p: argparse.ArgumentParser, when: str = "") -> None:
    p.add_argument(
        "--save-controls",
        metavar="CTRL.npz",
        help=f"{when}also write the model, initial state and every step's controls and states, to replay "
        "(kinema physics replay)",
    )


def _add_export(commands: argparse._SubParsersAction) -> None:
    p = add_command(
        commands,
        "export",
        cmd_export,
        "write the character as MJCF (or URDF), and the clip as qpos",
        "Write the BVH skeleton as a MuJoCo MJCF model (or URDF with --urdf): bodies named after the "
        "joints, a free root, hinges in each joint's channel order, slides for position channels, capsules, "
        "de Leva (1996) masses, motors with stable-PD gains, a ground plane.",
        examples=("kinema physics export walk.bvh -o walk.xml --motion walk_qpos.npz",),
    )
    p.add_argument("file", metavar="FILE.bvh")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="the model: MJCF (.xml) or, with --urdf, URDF")
    p.add_argument("--urdf", action="store_true", help="write URDF instead of MJCF")
    p.add_argument("--motion", metavar="QPOS.npz", help="also write the clip as MuJoCo qpos per frame (.npz)")
    p.add_argument("--limits", action="store_true", help="joint ranges: the clip's range plus 10 degrees")
    _add_model_options(p)


def _add_check(commands: argparse._SubParsersAction) -> None:
    p = add_command(
        commands,
        "check",
        cmd_check,
        "how physically plausible a clip is (inverse dynamics)",
        "Inverse dynamics of the clip (MuJoCo's mj_inverse, finite differences): the force and torque "
        "the root would need beyond what the ground can give, joint torques, feet below the ground, foot sliding.",
        examples=("kinema physics check walk.bvh --json",),
    )
    p.add_argument("file", metavar="FILE.bvh")
    add_json_option(p, "the report")
    p.add_argument("--frames", action="store_true", help="with --json: add the per-frame series")
    add_report_option(p, "the report with its per-frame series")
    p.add_argument(
        "--cutoff",
        type=number,
        default=8.0,
        metavar="HZ",
        help="low-pass the velocities at HZ before differentiating (default 8; 0: raw differences)",
    )
    _add_model_options(p)


def _add_track(commands: argparse._SubParsersAction) -> None:
    p = add_command(
        commands,
        "track",
        cmd_track,
        "simulate the character tracking the clip (stable PD)",
        "Simulate the character with stable PD control (Tan et al. 2011) toward the clip, physics and "
        "control at 600 Hz. --assist root adds the 'hand of god' on the root; --assist none balances a standing "
        "clip without external force. --method samcon (with --assist none) tracks any clip by sampling "
        "(Liu et al. 2010, 2015). Writes the simulated motion as BVH on the same skeleton.",
        examples=(
            "kinema physics track walk.bvh -o sim.bvh --report r.json",
            "kinema physics track idle.bvh -o sim.bvh --assist none --seconds 10 --push 3:150,0,0",
            "kinema physics track walk.bvh --assist none --method samcon --seconds 10 --workers 2 -o sim.bvh "
            "--report r.json --save-controls ctrl.npz",
        ),
    )
    p.add_argument("file", metavar="FILE.bvh")
    add_bvh_output_options(p)
    p.add_argument("--assist", choices=("root", "none"), default="root", help="hand of god on the root, or none")
    p.add_argument(
        "--method",
        choices=("stable-pd", "samcon"),
        default="stable-pd",
        help="stable PD with feed-forward (default), or SAMCON's sampling (with --assist none)",
    )
    p.add_argument("--seconds", type=positive, default=None, metavar="S", help="simulate S seconds (default: the clip)")
    _add_start_option(p, "start T seconds into the clip")
    p.add_argument(
        "--workers",
        type=workers,
        default=1,
        metavar="N",
        help="SAMCON: simulate samples in N threads of this process (MuJoCo releases the GIL; N=auto: the "
        "CPUs this process may use; default 1)",
    )
    p.add_argument(
        "--samples", type=count, default=200, metavar="N", help="SAMCON: samples per 0.1 s segment (default 200)"
    )
    add_seed_option(p, "SAMCON's samples are drawn from")
    p.add_argument(
        "--assist-hz",
        type=positive,
        default=None,
        metavar="F",
        help="natural frequency of the hand of god's PD (default: --gain-hz's); lower is weaker",
    )
    p.add_argument(
        "--push",
        action="append",
        metavar="T:FX,FY,FZ",
        help="push the root body with FX,FY,FZ newtons (file axes) for 0.1 s from T seconds; repeatable",
    )
    add_report_option(p, "the tracking report")
    _add_save_controls_option(p, "with --assist none: ")
    _add_model_options(p)


def _add_replay(commands: argparse._SubParsersAction) -> None:
    p = add_command(
        commands,
        "replay",
        cmd_replay,
        "replay a control record (MuJoCo only) and write its states as BVH",
        "Load the model of CTRL.npz (kinema physics track --save-controls), set its initial state and step it "
        "with the recorded controls and no other force; write the states as BVH on the reference's skeleton, "
        "say whether they reproduce the recorded ones and check the rules of an unassisted run "
        "(exit 1 if a rule is broken or the states differ).",
        examples=("kinema physics replay ctrl.npz -o replay.bvh --report replay.json",),
    )
    p.add_argument("file", metavar="CTRL.npz")
    add_bvh_output_options(p)
    add_report_option(p, "the replay report (rules, peak forces)")


def _add_train(commands: argparse._SubParsersAction) -> None:
    p = add_command(
        commands,
        "train",
        cmd_train,
        "learn a policy that imitates the clip (DeepMimic, PPO)",
        "Learn a control policy by PPO that makes the character imitate the clip with joint torques only "
        "(DeepMimic, Peng et al. 2018): PD-target corrections at 30 Hz, physics at 1200 Hz, the paper's reward, "
        "reference state initialisation, the reference's next poses observed, and early termination (a fall, or the "
        "body --termination-distance off the reference). Needs the learn extra (JAX). Writes the policy "
        "as a plain .npz (weights, observation normalisation, the learning curve).",
        examples=("kinema physics train walk.bvh -o walk_policy.npz --minutes 10 --start 1 --end 4 --envs 2",),
    )
    p.add_argument("file", metavar="CLIP")
    p.add_argument("-o", "--output", required=True, metavar="POLICY.npz", help="the policy file to write")
    p.add_argument("--minutes", type=positive, required=True, metavar="M", help="train for M minutes (wall time)")
    _add_start_option(p, "the segment's start, T seconds into the clip")
    p.add_argument("--end", type=positive, default=None, metavar="T", help="the segment's end (default the clip's)")
    p.add_argument(
        "--hold",
        type=non_negative,
        default=IMITATION_HOLD_SECONDS,
        metavar="S",
        help="episodes run on S seconds past the segment's end, the reference holding its last frame "
        f"(default {IMITATION_HOLD_SECONDS:g}: they end at the segment's end)",
    )
    p.add_argument(
        "--termination-distance",
        type=positive,
        default=IMITATION_TERMINATION_DISTANCE,
        metavar="M",
        help="an episode ends when the bodies are M metres from the reference's on average, in the world "
        f"(default {IMITATION_TERMINATION_DISTANCE:g}; and always at a torso or head contact)",
    )
    p.add_argument(
        "--envs",
        type=count,
        default=1,
        metavar="N",
        help="environments, each in its own worker process (spawned) when N > 1 (default 1: in this process)",
    )
    add_seed_option(p, "of the policy's weights and the environments")
    _add_model_options(p, gain_hz=IMITATION_GAIN_HZ)


def _add_imitate(commands: argparse._SubParsersAction) -> None:
    p = add_command(
        commands,
        "imitate",
        cmd_imitate,
        "run a trained policy (or none: PD toward the reference) on the clip",
        "Simulate the character imitating the clip from --start for --seconds with a policy from kinema physics "
        "train, or --policy none: PD toward the reference with no learned correction (the baseline). Nothing "
        "helps the character: every force is its actuators' (--save-controls writes them for replay). Writes "
        "the simulated motion as BVH; the report gives how long it stayed up and its joint error.",
        examples=(
            "kinema physics imitate walk.bvh --policy walk_policy.npz --seconds 5 --start 1 -o sim.bvh "
            "--report r.json --save-controls ctrl.npz",
        ),
    )
    p.add_argument("file", metavar="CLIP")
    add_bvh_output_options(p)
    p.add_argument("--policy", required=True, metavar="POLICY.npz|none", help="a policy file, or none")
    p.add_argument("--seconds", type=positive, required=True, metavar="S", help="simulate S seconds")
    _add_start_option(p, "start T seconds into the clip")
    p.add_argument(
        "--perturb",
        type=non_negative,
        default=0.0,
        metavar="SIGMA",
        help="start perturbed: Gaussian noise of SIGMA on every joint's velocity (rad/s, m/s), drawn from --seed "
        "(default 0: the reference's state). A run is one sample; a few seeds show how robust a policy is",
    )
    add_seed_option(p, "of --perturb's noise")
    _add_save_controls_option(p)
    add_report_option(p, "the imitation report")
    _add_model_options(p, gain_hz=IMITATION_GAIN_HZ)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``physics`` (export, check, track, replay, train, imitate) to the ``kinema`` command's subparsers."""
    commands = add_group(
        sub,
        "physics",
        "simulated characters: MJCF/URDF export, plausibility check, tracking, SAMCON, imitation (MuJoCo)",
        "BVH skeletons as physics-based characters in MuJoCo (pip install 'kinema[physics]'): "
        "one body per joint, hinges in channel order, de Leva (1996) masses, Z up, metres.",
    )
    for add in (_add_export, _add_check, _add_track, _add_replay, _add_train, _add_imitate):
        add(commands)
