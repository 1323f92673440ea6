"""The step loop of `bench env`, from Python: DroneEnv and DroneVectorEnv(2) with the CPU
camera on test_1, the same actions and seeds as `bench env`, steps per second.

    python bench/python_env.py [--steps 3000]

Run it beside `cargo run --release --bin bench -- env` (bench/env_vs_python.sh does both,
interleaved) and compare the two as a ratio.
"""

import argparse
import time

import kestrel

# Mostly straight, with turns, by step within the episode (src/bin/bench/main.rs: PATTERN).
PATTERN = [1] * 8 + [0, 0, 2, 2]


def single(steps: int) -> tuple:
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
    return steps / (time.perf_counter() - start), next_seed


class Sequential:
    """Seeds n, n + 1, ... in the order the environments ask for them: the seeds `bench env`
    gives its autoresets, so that both loops fly the same episodes (a reset costs as much as
    a few dozen steps)."""

    def __init__(self, first: int):
        self.next = first

    def integers(self, _high):
        self.next += 1
        return self.next - 1


def batch(n: int, steps: int) -> tuple:
    envs = kestrel.DroneVectorEnv(["scenes/test_1.ron"] * n, renderer="cpu")
    start = time.perf_counter()
    envs.reset(seed=0)
    envs._np_random = Sequential(n)
    # The loop's own counters in plain Python, as `bench env` keeps them in plain Rust: numpy
    # calls on arrays of 2 cost this loop more than the env's wrapper costs it.
    k = [0] * n
    ended = [False] * n
    for _ in range(steps):
        actions = [PATTERN[k[i] % len(PATTERN)] for i in range(n)]
        _, _, terminated, truncated, _ = envs.step(actions)
        k = [0 if ended[i] else k[i] + 1 for i in range(n)]
        ended = (terminated | truncated).tolist()
    return n * steps / (time.perf_counter() - start), envs._np_random.next


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps per environment")
    args = parser.parse_args()
    for name, (rate, episodes) in [
        ("DroneEnv, CPU camera, test_1, 1 env(s)", single(args.steps)),
        ("DroneVectorEnv, CPU camera, test_1, 2 env(s)", batch(2, args.steps)),
    ]:
        print(f"{name:<48} {rate:>8.0f} steps/s ({episodes} episodes begun)")


if __name__ == "__main__":
    main()
