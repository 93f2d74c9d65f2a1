"""Train a PPO policy (Stable-Baselines3, the `rl` extra) on mjheli/Hover-v0 or mjheli/Waypoints-v0.

    python scripts/train_ppo.py [--env mjheli/Hover-v0] [--timesteps N] [--envs N] [--seed S]
                                [--out OUT] [--figure FILE]

The episodes run as one batch on the reference model (`mjheli.envs.vector`), one compiled call per
20 ms step, behind SB3's VecEnv interface (`mjheli.envs.sb3`). Writes OUT.zip (the SB3 model),
OUT.npz (the policy's network for `mjheli.envs.policy.PolicyController`, which flies it without
PyTorch) and OUT.json (the learning curve: the mean return of the episodes that ended in each
rollout, and the training's wall time); --figure draws the curve. OUT is hover-ppo here by default;
`--out models/policies/hover-ppo --figure docs/figures/ppo_learning.png` replaces the shipped policy.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

import gymnasium
import numpy as np

from mjheli.cli import figure_argument
from mjheli.envs.policy import HOVER_PPO, export_policy
from mjheli.envs.sb3 import sb3_vec_env  # importing mjheli.envs registers the environments
from mjheli.errors import MjheliError
from mjheli.recording.files import check_target

SHIPPED = HOVER_PPO.with_suffix("")  # where the package's policy lies
# PPO's exploration starts at a standard deviation of e^-1 = 0.37 of an action's half range: SB3's
# default of 1 flips the collective from stop to stop, and every episode ends in the first second.
LOG_STD_INIT = -1.0
GAMMA = 0.995  # a horizon of 200 steps, 4 s: about the time a recovery takes (Table 11.5)


def run(env_id: str = "mjheli/Hover-v0", timesteps: int = 6_000_000, envs: int = 64, seed: int = 0, out: Path | None = None,
        n_steps: int = 256, batch_size: int = 1024, **env_kwargs) -> dict:
    """Train PPO for `timesteps` environment steps; returns the model, the learning curve
    (timesteps, mean return per rollout), every ended episode's return and the wall time [s]."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    class Curve(BaseCallback):
        def __init__(self):
            super().__init__()
            self.returns, self.points = [], []
            self._rollout = []

        def _on_step(self) -> bool:
            self._rollout += [info["episode"]["r"] for info in self.locals["infos"] if "episode" in info]
            return True

        def _on_rollout_end(self) -> None:
            if self._rollout:
                self.points.append((self.num_timesteps, float(np.mean(self._rollout))))
                self.returns += self._rollout
                self._rollout = []

    vector = gymnasium.make_vec(env_id, num_envs=envs, vectorization_mode="vector_entry_point", **env_kwargs)
    # observations scaled by their running mean and spread, rewards by their return's (the episodes'
    # returns in the curve are the environment's own: the monitor sits below the scaling)
    env = VecNormalize(VecMonitor(sb3_vec_env(vector)), gamma=GAMMA)
    model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=min(batch_size, n_steps * envs), gamma=GAMMA, seed=seed,
                device="cpu", policy_kwargs={"log_std_init": LOG_STD_INIT}, verbose=0)
    curve = Curve()
    began = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=curve)
    wall = time.perf_counter() - began
    result = {"env": env_id, "timesteps": int(model.num_timesteps), "envs": envs, "seed": seed, "wall_time": wall,
              "curve": curve.points, "mean_return": float(np.mean(curve.returns[-100:])) if curve.returns else float("nan")}
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        model.save(out.with_suffix(".zip"))
        export_policy(model, env, out.with_suffix(".npz"))
        out.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
    return result | {"model": model, "normalize": env, "returns": curve.returns}


def draw_curve(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, returns = np.array(result["curve"]).T
    figure, axes = plt.subplots(figsize=(7, 3.5), layout="constrained")
    axes.plot(steps / 1e6, returns)
    axes.set(xlabel="environment steps [millions]", ylabel="mean episode return",
             title=f"PPO on {result['env']}: {result['envs']} episodes in a batch, {result['wall_time'] / 60:.0f} min on this machine")
    axes.grid(alpha=0.3)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _count(text: str) -> int:
    """A whole number >= 1 for argparse."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return value


def _policy_stem(text: str) -> Path:
    """OUT for argparse: OUT.zip, OUT.npz and OUT.json can be written there, checked before training."""
    stem = Path(text).with_suffix("") if text else Path(text)
    try:
        for suffix in (".zip", ".npz", ".json"):
            check_target(f"{stem}{suffix}" if text else "", "the policy")
    except MjheliError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return stem


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="mjheli/Hover-v0", choices=("mjheli/Hover-v0", "mjheli/Waypoints-v0"))
    parser.add_argument("--timesteps", type=_count, default=6_000_000, help="environment steps (default 6,000,000: the shipped policy's)")
    parser.add_argument("--envs", type=_count, default=64, help="episodes in the batch (default 64)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=_policy_stem, default=Path("hover-ppo"),
                        help=f"OUT.zip, OUT.npz and OUT.json are written (default hover-ppo; the shipped policy: {SHIPPED})")
    parser.add_argument("--figure", type=figure_argument, help="draw the learning curve into this PNG")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        result = run(args.env, args.timesteps, args.envs, args.seed, args.out)
        if args.figure:
            draw_curve(result, args.figure)
    except MjheliError as error:
        sys.exit(f"train_ppo.py: {error}")
    except KeyboardInterrupt:
        print("train_ppo.py: interrupted; nothing written", file=sys.stderr)
        raise SystemExit(130) from None
    print(f"{result['timesteps']} steps in {result['wall_time']:.0f} s; {len(result['returns'])} episodes ended "
          f"(last 100: mean return {result['mean_return']:.4g}); policy written to {args.out}.zip/.npz/.json")


if __name__ == "__main__":
    main()
