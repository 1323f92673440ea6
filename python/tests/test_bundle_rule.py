"""The bundle rule of bench/bundle.py: a candidate replaces a bundled model only when it flies
the validation suites better, and the bundle is left as it was otherwise.

Run from the repository root: `python -m pytest python/tests`.
"""

import csv
import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("bundle", ROOT / "bench" / "bundle.py")
bundle_rule = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bundle_rule)

FIELDS = ["policy", "map", "trial", "seed", "renderer", "outcome", "farthest_x_m", "time_s",
          "min_clearance_m"]


def write_flight(path, successes):
    """A validation flight: `successes[policy][suite]` successes out of 4 layouts."""
    path.mkdir()
    with open(path / "trials.csv", "w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        for policy, suites in successes.items():
            for suite, k in suites.items():
                for i in range(4):
                    w.writerow({"policy": policy, "map": suite, "trial": i, "seed": i,
                                "renderer": "cpu", "outcome": "success" if i < k else "collision",
                                "farthest_x_m": 24.0 if i < k else 5.0, "time_s": 10,
                                "min_clearance_m": 0.1})


def test_candidate_replaces_only_what_it_beats(tmp_path):
    bundle, candidates = tmp_path / "models", tmp_path / "candidates"
    for root in (bundle, candidates):
        for net in bundle_rule.NETWORKS:
            (root / net).mkdir(parents=True)
            (root / net / "model.bpk").write_text(f"{root.name} {net}")
    old = {net: f"{net}:{bundle}/{net}@mirror" for net in bundle_rule.NETWORKS}
    new = {net: f"{net}:{candidates}/{net}@mirror" for net in bundle_rule.NETWORKS}
    # 3dcnn: the candidate is better on the mean though worse on one suite; cnn: a tie on
    # success and on distance; dnn: worse.
    write_flight(tmp_path / "flight", {
        old["3dcnn"]: {"a": 4, "b": 1}, new["3dcnn"]: {"a": 3, "b": 3},
        old["cnn"]: {"a": 2, "b": 2}, new["cnn"]: {"a": 3, "b": 1},
        old["dnn"]: {"a": 4, "b": 4}, new["dnn"]: {"a": 4, "b": 3},
    })
    bundle_rule.decide(tmp_path / "flight", candidates, bundle)
    assert (bundle / "3dcnn" / "model.bpk").read_text() == "candidates 3dcnn"
    assert (bundle / "cnn" / "model.bpk").read_text() == "models cnn"
    assert (bundle / "dnn" / "model.bpk").read_text() == "models dnn"
    decision = json.loads((candidates / "decision.json").read_text())
    assert [decision[n]["replaced"] for n in bundle_rule.NETWORKS] == [True, False, False]
    assert decision["3dcnn"]["candidate"][0] == 0.75
