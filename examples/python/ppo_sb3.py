"""PPO from Stable-Baselines3 on kestrel's vector env, flown on test_1..4 as the Rust trials are.

Trains SB3's PPO with its ``MultiInputPolicy`` (NatureCNN on the 120x160x1 frame, an MLP on
the pose) on N drones flying generated layouts of ``scenes/train.ron`` (a fresh layout every
episode), for --timesteps decisions in all; then flies the trained policy (its most likely
action) --trials times on each test map, trial i with start seed i as ``trials`` does, and
prints the Rust report's tables (the format of summary.md).

    pip install ./python stable-baselines3
    python examples/python/ppo_sb3.py --timesteps 50000

The reward is the env's: progress along x, metres, minus 10 on a collision. 50 000 decisions
are 56 simulated minutes of flying; the bundle's imitation learners get 90 (the teacher's
60-minute session and two DAgger rounds of 15), with a label on every frame. Run from the
repository root.
"""

import argparse
import time

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

import kestrel
from kestrel.sb3 import SB3VecEnv


def fly(model: PPO, trials: int) -> list:
    """(policy, map, outcome, farthest point) of `trials` trials on each test map."""
    results = []
    for i in range(1, 5):
        env = kestrel.DroneEnv(f"test_{i}")
        for trial in range(trials):
            obs, info = env.reset(seed=trial)
            while True:
                action, _ = model.predict(obs, deterministic=True)
                obs, _, terminated, truncated, info = env.step(int(action))
                if terminated or truncated:
                    break
            results.append(("ppo (SB3)", env.scene["name"], info["outcome"], info["farthest_x"]))
    return results


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=50_000, help="decisions in all, over the envs")
    parser.add_argument("--envs", type=int, default=2, help="drones stepped together")
    parser.add_argument("--scene", default="scenes/train.ron")
    parser.add_argument("--n-steps", type=int, default=256, help="PPO's rollout length per env")
    parser.add_argument("--trials", type=int, default=10, help="trials per test map")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's choice)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    env = VecMonitor(SB3VecEnv([args.scene] * args.envs))
    model = PPO(
        "MultiInputPolicy", env, n_steps=args.n_steps, batch_size=128, n_epochs=4,
        seed=args.seed, device="cpu", verbose=1,
    )
    start = time.perf_counter()
    model.learn(args.timesteps)
    seconds = time.perf_counter() - start
    print(f"trained {args.timesteps} decisions in {seconds:.0f} s ({args.timesteps / seconds:.0f} decisions/s, "
          f"torch {torch.__version__}, {torch.get_num_threads()} threads)")
    print()
    print(kestrel.summary(fly(model, args.trials)))


if __name__ == "__main__":
    main()
