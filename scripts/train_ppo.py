"""Train a PPO policy (Stable-Baselines3, the `rl` extra) on mjheli/Hover-v0 or mjheli/Waypoints-v0.

    python scripts/train_ppo.py [--env mjheli/Hover-v0] [--timesteps N] [--envs N] [--seed S] [--out policy.zip]

The episodes run as one batch on the reference model (`mjheli.envs.vector`), one compiled call per
20 ms step, behind SB3's VecEnv interface (`mjheli.envs.sb3`). Prints the mean return of the
episodes that ended during training, and saves the policy.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium
import numpy as np

from mjheli.envs.sb3 import sb3_vec_env  # importing mjheli.envs registers the environments


def run(env_id: str = "mjheli/Hover-v0", timesteps: int = 100_000, envs: int = 16, seed: int = 0, out: Path | None = None,
        n_steps: int = 256, **env_kwargs) -> dict:
    """Train PPO for `timesteps` environment steps; returns the episodes' returns and the policy."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    vector = gymnasium.make_vec(env_id, num_envs=envs, vectorization_mode="vector_entry_point", **env_kwargs)
    env = VecMonitor(sb3_vec_env(vector))
    model = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=min(64, n_steps * envs), seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=timesteps)
    returns = [episode["r"] for episode in model.ep_info_buffer]
    if out is not None:
        model.save(out)
    return {"model": model, "returns": returns, "mean_return": float(np.mean(returns)) if returns else float("nan")}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="mjheli/Hover-v0", choices=("mjheli/Hover-v0", "mjheli/Waypoints-v0"))
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("policy.zip"))
    args = parser.parse_args(argv)
    result = run(args.env, args.timesteps, args.envs, args.seed, args.out)
    print(f"{len(result['returns'])} episodes ended in training (last 100: mean return {result['mean_return']:.4g}); "
          f"policy saved to {args.out}")


if __name__ == "__main__":
    main()
