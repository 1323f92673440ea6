"""The bundle rules of bench/bundle.sh. Standard library only.

    python3 bench/bundle.py pick RUNS CANDIDATES SEED... [--ensemble NET,...]
    python3 bench/bundle.py decide FLIGHT CANDIDATES BUNDLE
    python3 bench/bundle.py times WORK

`pick`: for each network, the training seed whose DAgger run chose the round with the best
mean success over the validation suites (then the farthest mean point) is copied, without
its checkpoints, to CANDIDATES/NET. A network named by `--ensemble` gets, instead, every
seed's chosen round as an ensemble: CANDIDATES/NET/seed-S for each seed, in the order
given, and an `ensemble.json` naming them (so SEEDS fixes its members before any flight).
Reads only `chosen.json`, which only validation flights write. RUNS holds
`NET-sSEED/chosen.json` (bench/compare_networks.sh kestrel).

`decide`: FLIGHT is one `trials` run of the bundle (`NET:BUNDLE/NET@mirror`) and the
candidates (`NET:CANDIDATES/NET@mirror`) on the validation suites (bench/bundle.sh flies
their second draw, layouts 5 000 500 000 + i, which `pick`'s rounds were not chosen on). A
candidate replaces BUNDLE/NET only if its mean success over the suites is higher (then, on a
tie, its mean farthest point); otherwise the bundle stays. The decision is written to
CANDIDATES/decision.json. Reads only the validation flight.

`times`: the wall time of each step of a finished bench/bundle.sh WORK, from the times its
files were last written (each step's last file, in the order they were written; from the
teacher session's first file). Meaningful for a run that went through once: a step resumed
or run again later moves its time.
"""

import csv
import json
import shutil
import sys
from collections import defaultdict
from pathlib import Path

NETWORKS = ("3dcnn", "cnn", "dnn")


def copy_model(seed: str, chosen: dict, target: Path) -> None:
    """Copies the chosen round's model to `target`, without its checkpoints, with its
    `chosen.json` (the seed added)."""
    model = Path(chosen["model"])
    shutil.rmtree(target, ignore_errors=True)
    shutil.copytree(model, target, ignore=shutil.ignore_patterns("checkpoint"))
    (target / "chosen.json").write_text(json.dumps(
        {"seed": int(seed), **chosen, "model": str(model)}, indent=2) + "\n")


def pick(runs: Path, candidates: Path, seeds: list, ensembles: set) -> None:
    for network in NETWORKS:
        best, rounds = None, []
        for seed in seeds:
            chosen = json.loads((runs / f"{network}-s{seed}" / "chosen.json").read_text())
            score = (chosen["validation_success"], chosen["validation_mean_farthest_m"])
            print(f"{network} seed {seed}: round {chosen['round']}, "
                  f"{100 * score[0]:.1f} % mean validation success, {score[1]:.2f} m")
            rounds.append((seed, chosen))
            if best is None or score > best[0]:
                best = (score, seed, chosen)
        target = candidates / network
        if network in ensembles:
            shutil.rmtree(target, ignore_errors=True)
            for seed, chosen in rounds:
                copy_model(seed, chosen, target / f"seed-{seed}")
            members = [f"seed-{seed}" for seed, _ in rounds]
            (target / "ensemble.json").write_text(json.dumps({"members": members}) + "\n")
            print(f"candidate {network}: the ensemble of seeds {', '.join(seeds)}")
        else:
            _, seed, chosen = best
            copy_model(seed, chosen, target)
            print(f"candidate {network}: seed {seed}, round {chosen['round']} ({chosen['model']})")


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


def times(work: Path) -> None:
    session = work / "data" / "teacher-120m"
    files = [f for f in session.rglob("*") if f.is_file()]
    if not files:
        sys.exit(f"{session}: no teacher session")
    ends = [("the teacher's session", session / "manifest.json")]
    for run in sorted((work / "kestrel").glob("*-s*")):
        kind = "behaviour cloning" if "-bc-" in run.name else "DAgger rounds"
        ends.append((f"{run.name}: {kind}", run / ("eval.json" if "-bc-" in run.name
                                                    else "chosen.json")))
    ends += [("the candidates' and the bundle's validation flight",
              work / "bundle-validation" / "summary.md"),
             ("the test maps", work / "bundle-test" / "summary.md"),
             ("the fresh layouts", work / "bundle-fresh" / "summary.md")]
    missing = [str(f) for _, f in ends if not f.exists()]
    if missing:
        sys.exit("not finished: no " + ", ".join(missing))
    start = previous = min(f.stat().st_mtime for f in files)
    for name, end in sorted(ends, key=lambda e: e[1].stat().st_mtime):
        at = end.stat().st_mtime
        print(f"{(at - previous) / 60:6.1f} min  {name}")
        previous = at
    print(f"{(previous - start) / 60:6.1f} min  in all, {work}")


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "pick":
        args, ensembles = sys.argv[4:], set()
        if "--ensemble" in args:
            i = args.index("--ensemble")
            ensembles = set(args[i + 1].split(",")) if i + 1 < len(args) else set()
            if not ensembles <= set(NETWORKS):
                sys.exit(f"--ensemble: networks are {', '.join(NETWORKS)}")
            args = args[:i] + args[i + 2:]
        pick(Path(sys.argv[2]), Path(sys.argv[3]), args, ensembles)
    elif len(sys.argv) == 5 and sys.argv[1] == "decide":
        decide(Path(sys.argv[2]), Path(sys.argv[3]), Path(sys.argv[4]))
    elif len(sys.argv) == 3 and sys.argv[1] == "times":
        times(Path(sys.argv[2]))
    else:
        sys.exit(__doc__)
