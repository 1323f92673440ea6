"""Many kestrel environments under Ray: rollouts of a policy over maps x seeds, spread over
Ray workers (one DroneEnv each), gathered into the Rust report's success table.

    pip install ./python "ray[default]"
    python examples/python/ray_rollouts.py --policy expert --trials 10 --workers 2

On a cluster, start Ray there (`ray start --head` / `ray start --address ...`) and pass
`--address auto`; every node needs the package installed and the repository's scenes/ and
model folders at the same path. Run from the repository root.
"""

import argparse
import time
from pathlib import Path

import ray

import kestrel


@ray.remote
class Pilot:
    """One worker: a policy flying whole episodes in its own DroneEnv."""

    def __init__(self, policy: str, renderer: str):
        self.policy = kestrel.policy(policy)
        self.renderer = renderer

    def fly(self, scene: str, seed: int) -> dict:
        env = kestrel.DroneEnv(scene, renderer=self.renderer)
        self.policy.reset()
        env.reset(seed=seed)
        steps = 0
        while True:
            _, _, terminated, truncated, info = env.step(self.policy.act(env))
            steps += 1
            if terminated or truncated:
                return {"map": env.scene["name"], "seed": seed, "steps": steps, **info}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="expert", help="NAME[:ARG], as trials --policy")
    parser.add_argument("--maps", nargs="+", default=[f"scenes/test_{i}.ron" for i in range(1, 5)])
    parser.add_argument("--trials", type=int, default=10, help="trials per map, seeds 0..N-1")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--renderer", default="cpu", help='"cpu", or "none" for no camera')
    parser.add_argument("--address", default=None, help="a running Ray cluster, e.g. auto")
    args = parser.parse_args()
    ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    renderer = None if args.renderer == "none" else args.renderer
    pilots = [Pilot.remote(args.policy, renderer) for _ in range(args.workers)]
    jobs = [(str(Path(m)), s) for m in args.maps for s in range(args.trials)]
    start = time.perf_counter()
    futures = [pilots[k % len(pilots)].fly.remote(m, s) for k, (m, s) in enumerate(jobs)]
    results = ray.get(futures)
    wall = time.perf_counter() - start
    print(kestrel.summary([(args.policy, r["map"], r["outcome"], r["farthest_x"]) for r in results]))
    steps = sum(r["steps"] for r in results)
    print(f"{len(results)} episodes, {steps} steps in {wall:.1f} s on {args.workers} workers "
          f"({steps / wall:.0f} steps/s)")


if __name__ == "__main__":
    main()
