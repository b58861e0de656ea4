"""``kinema learn pfnn``: train a phase-functioned network on clips (the ``learn`` extra, JAX).

A thin wrapper over :mod:`kinema.learn`: the clips make a matching database (every clip kept, as
``kinema synth`` reads them), its rows the training data; training shows its progress on a
terminal and the model is written whole or not at all.
"""

from __future__ import annotations

import argparse
import time

from .options import add_command, add_group, add_seed_option, check_output, count, positive, writing, written
from .progress import Progress
from .synthesis import _add_db_options, _database


def cmd_learn_pfnn(args: argparse.Namespace) -> int:
    from ..learn.data import prepare
    from ..learn.model import write_model
    from ..learn.training import HIDDEN, TrainSettings, _jax, train

    began = time.perf_counter()
    check_output(args.output)
    _jax()  # say at once that JAX is missing, before reading the clips
    db = _database(args.db, args, require_future=False)
    data = prepare(db)
    spent = (time.perf_counter() - began) / 60.0  # the budget counts from the command's start: reading included
    settings = TrainSettings(
        hidden=HIDDEN if args.hidden is None else args.hidden,
        dropout=args.dropout,
        batch=args.batch,
        learning_rate=args.learning_rate,
        epochs=args.epochs,
        minutes=max(args.minutes - spent, 0.01),
        seed=args.seed,
        validation=args.validation,
        input_noise=args.input_noise,
        rollout=args.rollout,
        l1=args.l1,
    )
    with Progress(settings.epochs, "training", unit="epoch") as bar:

        def progress(epoch: int, epochs: int, loss: float, val: float | None, left: float) -> None:
            held = "" if val is None else f", validation {val:.4f}"
            bar.update(1, f"loss {loss:.4f}{held}, {left:.0f} s left")

        model = train(data, settings, progress)
    with writing(args.output):
        write_model(model, args.output)
    s = model.settings
    h = model.history
    best = h[s["best_epoch"] - 1]
    kept = f"validation loss {best[2]:.4f}" if s["validation_rows"] else f"loss {best[1]:.4f}"
    written(
        args.output,
        f": {model.hidden} hidden units ({model.num_parameters} weights), {s['epochs_run']} epochs in "
        f"{s['seconds']:.0f} s on {s['rows']} rows; kept epoch {s['best_epoch']} ({kept})",
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``learn pfnn`` to the ``kinema`` command's subparsers."""
    ops = add_group(
        sub,
        "learn",
        "train a learned character controller on clips (the learn extra: JAX)",
        "Learned character control: a phase-functioned network (Holden, Komura and Saito 2017) trained on "
        "clips of one skeleton, on a CPU in minutes.",
        examples=("kinema learn pfnn --db idle.bvh walk.bvh turn.bvh --mirror -o pfnn.npz --minutes 5",),
        what="MODEL",
    )
    p = add_command(
        ops,
        "pfnn",
        cmd_learn_pfnn,
        "train a phase-functioned network and save it as one .npz",
        "Train a phase-functioned network: the root trajectory (1 s back, 5/6 s ahead) and the previous pose "
        "in, the next pose, root motion, phase rate and foot contacts out; the phase comes from the foot "
        "contacts. Stops after --epochs or before the --minutes budget runs out, and keeps the epoch with "
        "the lowest validation loss.",
    )
    _add_db_options(p)
    p.add_argument("-o", "--output", required=True, metavar="MODEL.npz")
    p.add_argument(
        "--minutes", type=positive, default=5.0, metavar="M", help="time budget from the start, clips read (default 5)"
    )
    p.add_argument("--epochs", type=count, default=1000, metavar="N", help="at most this many epochs (default 1000)")
    add_seed_option(p, "of the weights, shuffling, dropout and validation blocks")
    p.add_argument(  # the default is kinema.learn.training.HIDDEN's, not imported here: the parser stays light
        "--hidden", type=count, default=None, metavar="H", help="units per hidden layer (default 256)"
    )
    p.add_argument("--batch", type=count, default=32, metavar="B", help="rollouts per minibatch (default 32)")
    p.add_argument("--learning-rate", type=positive, default=1e-3, metavar="R", help="Adam's (default 0.001)")
    p.add_argument("--dropout", type=float, default=0.3, metavar="P", help="share of each layer's inputs dropped")
    p.add_argument("--validation", type=float, default=0.1, metavar="P", help="share of rows held out, in 1 s blocks")
    p.add_argument(
        "--input-noise",
        type=float,
        default=0.1,
        metavar="S",
        help="Gaussian noise (normalised units) on the previous pose's inputs in training (default 0.1)",
    )
    p.add_argument(
        "--rollout",
        type=count,
        default=8,
        metavar="R",
        help="train on R consecutive frames, feeding the network's own poses back (default 8; 1: frame by frame)",
    )
    p.add_argument("--l1", type=float, default=0.0, metavar="G", help="L1 weight regularisation (default 0: none)")
