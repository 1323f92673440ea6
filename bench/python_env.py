"""The step loop of `bench env`, from Python: DroneEnv and DroneVectorEnv(2) with the CPU
camera on test_1, the same actions and seeds, steps per second.

    python bench/python_env.py [--steps 3000]

Run it beside `cargo run --release --bin bench -- env` (bench/env_vs_python.sh does both,
interleaved) and compare the two as a ratio.
"""

import argparse
import time

import numpy as np

import kestrel

# Mostly straight, with turns, by step within the episode (src/bin/bench/main.rs: PATTERN).
PATTERN = [1] * 8 + [0, 0, 2, 2]


def single(steps: int) -> float:
    env = kestrel.DroneEnv("scenes/test_1.ron", renderer="cpu")
    start = time.perf_counter()
    env.reset(seed=0)
    next_seed, k = 1, 0
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(PATTERN[k % len(PATTERN)])
        k += 1
        if terminated or truncated:
            env.reset(seed=next_seed)
            next_seed, k = next_seed + 1, 0
    return steps / (time.perf_counter() - start)


def batch(n: int, steps: int) -> float:
    envs = kestrel.DroneVectorEnv(["scenes/test_1.ron"] * n, renderer="cpu")
    start = time.perf_counter()
    envs.reset(seed=0)
    k = np.zeros(n, dtype=int)
    ended = np.zeros(n, dtype=bool)
    for _ in range(steps):
        actions = [PATTERN[k[i] % len(PATTERN)] for i in range(n)]
        _, _, terminated, truncated, _ = envs.step(actions)
        k = np.where(ended, 0, k + 1)
        ended = terminated | truncated
    return n * steps / (time.perf_counter() - start)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps per environment")
    args = parser.parse_args()
    print(f"{'DroneEnv, CPU camera, test_1, 1 env(s)':<48} {single(args.steps):>8.0f} steps/s")
    print(f"{'DroneVectorEnv, CPU camera, test_1, 2 env(s)':<48} {batch(2, args.steps):>8.0f} steps/s")


if __name__ == "__main__":
    main()
