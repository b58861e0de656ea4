"""Make the learning curve of the README's "Imitation by learning (DeepMimic)" section.

    python docs/make_imitation_curve.py POLICY.npz [POLICY.npz ...]   # needs matplotlib

Reads each policy's learning curve (``kinema physics train`` keeps it in the policy file) and writes
docs/images/imitation_curve.png: samples against the mean episode return, the mean episode length
and the mean reward per step, one line per policy (a dot where the policy that was kept was taken);
and the last policy's curve as numbers, docs/images/imitation_curve.csv.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from kinema.learn.ppo import CURVE_COLUMNS, read_policy  # noqa: E402

OUT = Path(__file__).resolve().parent / "images" / "imitation_curve.png"
plt.rcParams.update({"figure.dpi": 80, "font.size": 9, "axes.grid": True, "grid.alpha": 0.3})


def main(paths: list[str]) -> None:
    fig, (return_ax, length_ax, reward_ax) = plt.subplots(1, 3, figsize=(13, 3.4))
    column = {k: i for i, k in enumerate(CURVE_COLUMNS)}
    for path in paths:
        policy = read_policy(path)
        curve = policy.curve
        samples = curve[:, column["samples"]]
        minutes = curve[-1, column["seconds"]] / 60
        label = f"{Path(str(policy.meta.get('clip', path))).stem}, {minutes:.0f} min"
        if "seed" in policy.meta:
            label += f", seed {policy.meta['seed']:.0f}"
        if "ppo_steps" in policy.meta:
            label += f", {policy.meta['ppo_steps']:.0f}/update"
        length = curve[:, column["episode_length"]] / 30.0  # 30 Hz actions: seconds
        (line,) = return_ax.plot(samples, curve[:, column["episode_return"]], label=label)
        if "kept_samples" in policy.meta:  # the policy kept: the best deterministic episode from the start
            at = int(np.argmin(np.abs(samples - policy.meta["kept_samples"])))
            return_ax.plot(samples[at], curve[at, column["episode_return"]], "o", color=line.get_color(), ms=8, mec="k")
        length_ax.plot(samples, length, label=label)
        reward_ax.plot(samples, curve[:, column["step_reward"]], label=label)
    return_ax.set(xlabel="samples (30 Hz actions)", ylabel="mean episode return", title="reward per episode")
    length_ax.set(xlabel="samples (30 Hz actions)", ylabel="mean episode length (s)", title="episode length")
    reward_ax.set(xlabel="samples (30 Hz actions)", ylabel="mean reward per step", title="reward per step")
    reward_ax.set_ylim(0, 1)
    reward_ax.legend(loc="upper right", fontsize=7)  # the reward per step leaves its top free
    fig.tight_layout()
    fig.savefig(OUT)
    np.savetxt(OUT.with_suffix(".csv"), policy.curve, delimiter=",", fmt="%.6g", header=",".join(CURVE_COLUMNS))
    print(f"wrote {OUT} ({len(paths)} curves, last {int(np.max(samples))} samples)")


if __name__ == "__main__":
    main(sys.argv[1:])
