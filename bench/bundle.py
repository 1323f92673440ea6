"""The bundle rule of bench/bundle.sh: for each network, the training seed whose DAgger run
chose a round with the best mean success over the validation suites (then the farthest mean
point), copied without its checkpoints into the bundle folder. Reads only `chosen.json`,
which only validation flights write.

    python3 bench/bundle.py RUNS BUNDLE SEED...

RUNS holds `NET-sSEED/chosen.json` (bench/compare_networks.sh kestrel); BUNDLE is
assets/models. Standard library only.
"""

import json
import shutil
import sys
from pathlib import Path


def main(runs: Path, bundle: Path, seeds: list) -> None:
    for network in ("3dcnn", "cnn", "dnn"):
        candidates = []
        for seed in seeds:
            chosen = json.loads((runs / f"{network}-s{seed}" / "chosen.json").read_text())
            score = (chosen["validation_success"], chosen["validation_mean_farthest_m"])
            print(f"{network} seed {seed}: round {chosen['round']}, "
                  f"{100 * score[0]:.1f} % mean validation success, {score[1]:.2f} m")
            candidates.append((score, seed, chosen))
        score, seed, chosen = max(candidates, key=lambda c: c[0])
        model = Path(chosen["model"])
        target = bundle / network
        shutil.rmtree(target, ignore_errors=True)
        shutil.copytree(model, target, ignore=shutil.ignore_patterns("checkpoint"))
        (target / "chosen.json").write_text(json.dumps(
            {"seed": int(seed), **chosen, "model": str(model)}, indent=2) + "\n")
        print(f"bundled {network}: seed {seed}, round {chosen['round']} ({model})")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3:])
