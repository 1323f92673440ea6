"""The bundle rules of bench/bundle.sh. Standard library only.

    python3 bench/bundle.py pick RUNS CANDIDATES SEED...
    python3 bench/bundle.py decide FLIGHT CANDIDATES BUNDLE

`pick`: for each network, the training seed whose DAgger run chose the round with the best
mean success over the validation suites (then the farthest mean point) is copied, without
its checkpoints, to CANDIDATES/NET. Reads only `chosen.json`, which only validation flights
write. RUNS holds `NET-sSEED/chosen.json` (bench/compare_networks.sh kestrel).

`decide`: FLIGHT is one `trials` run of the bundle (`NET:BUNDLE/NET@mirror`) and the
candidates (`NET:CANDIDATES/NET@mirror`) on the validation suites (bench/bundle.sh flies
their second draw, layouts 5 000 500 000 + i, which `pick`'s rounds were not chosen on). A
candidate replaces BUNDLE/NET only if its mean success over the suites is higher (then, on a
tie, its mean farthest point); otherwise the bundle stays. The decision is written to
CANDIDATES/decision.json. Reads only the validation flight.
"""

import csv
import json
import shutil
import sys
from collections import defaultdict
from pathlib import Path

NETWORKS = ("3dcnn", "cnn", "dnn")


def pick(runs: Path, candidates: Path, seeds: list) -> None:
    for network in NETWORKS:
        best = None
        for seed in seeds:
            chosen = json.loads((runs / f"{network}-s{seed}" / "chosen.json").read_text())
            score = (chosen["validation_success"], chosen["validation_mean_farthest_m"])
            print(f"{network} seed {seed}: round {chosen['round']}, "
                  f"{100 * score[0]:.1f} % mean validation success, {score[1]:.2f} m")
            if best is None or score > best[0]:
                best = (score, seed, chosen)
        _, seed, chosen = best
        model = Path(chosen["model"])
        target = candidates / network
        shutil.rmtree(target, ignore_errors=True)
        shutil.copytree(model, target, ignore=shutil.ignore_patterns("checkpoint"))
        (target / "chosen.json").write_text(json.dumps(
            {"seed": int(seed), **chosen, "model": str(model)}, indent=2) + "\n")
        print(f"candidate {network}: seed {seed}, round {chosen['round']} ({model})")


def suite_scores(flight: Path) -> dict:
    """Per policy spec: (mean success over suites, mean farthest point over suites, suites)."""
    rows = defaultdict(lambda: defaultdict(list))
    with open(flight / "trials.csv", newline="") as f:
        for row in csv.DictReader(f):
            rows[row["policy"]][row["map"]].append(row)
    scores = {}
    for policy, suites in rows.items():
        success = [sum(r["outcome"] == "success" for r in rs) / len(rs) for rs in suites.values()]
        farthest = [sum(float(r["farthest_x_m"]) for r in rs) / len(rs) for rs in suites.values()]
        per_suite = {s: round(v, 4) for s, v in zip(suites, success)}
        scores[policy] = (sum(success) / len(success), sum(farthest) / len(farthest), per_suite)
    return scores


def decide(flight: Path, candidates: Path, bundle: Path) -> None:
    scores = suite_scores(flight)
    decision = {}
    for network in NETWORKS:
        old = scores.get(f"{network}:{bundle}/{network}@mirror")
        new = scores.get(f"{network}:{candidates}/{network}@mirror")
        if old is None or new is None:
            sys.exit(f"{flight}/trials.csv: no row of {network}:{bundle}/{network}@mirror "
                     f"or of {network}:{candidates}/{network}@mirror")
        replace = new[:2] > old[:2]
        print(f"{network}: bundle {100 * old[0]:.1f} %, candidate {100 * new[0]:.1f} % mean "
              f"validation success: {'replaced' if replace else 'kept'}")
        if replace:
            shutil.rmtree(bundle / network, ignore_errors=True)
            shutil.copytree(candidates / network, bundle / network)
        decision[network] = {"replaced": replace, "bundle": old, "candidate": new}
    (candidates / "decision.json").write_text(json.dumps(decision, indent=2) + "\n")


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "pick":
        pick(Path(sys.argv[2]), Path(sys.argv[3]), sys.argv[4:])
    elif len(sys.argv) == 5 and sys.argv[1] == "decide":
        decide(Path(sys.argv[2]), Path(sys.argv[3]), Path(sys.argv[4]))
    else:
        sys.exit(__doc__)
