"""How the learned students of a `trials` run fail on one suite: heading at the end, turns
held into the collision, where along the corridor, what they hit (from the layout each
suite trial's JSON holds), how many students fail each layout, how every pilot (the expert
too) approaches the fences it goes through and how near it passes the edges of their ways,
whether it heads to the side of each fence's way 3 m and 1 m before it, and, on the layouts
where a student hit a side wall, how far from the goal's direction each pilot turned there.
Standard library only.

    python3 bench/failures.py FLIGHT [SUITE] [GROUP...]

FLIGHT is a `trials --out` folder (its trials/*.json hold every trajectory); SUITE its suite
or map name (default draw3_clusters, the third draw's fences). Each GROUP, a substring of
policy specs, gets its own line of the heading and held-turn counts. The expert is left out.
"""

import json
import math
import statistics
import sys
from collections import Counter, defaultdict
from pathlib import Path


def failure(trial: dict) -> dict:
    """What a failed trial's trajectory ends in."""
    path = trial["trajectory"]
    last = path[-1]
    held = 0
    for point in reversed(path):
        if point["command"] != last["command"]:
            break
        held += 1
    return {
        "end_deg": abs(math.degrees(last["heading"])),
        "max_deg": max(abs(math.degrees(p["heading"])) for p in path),
        "turning": last["command"] != "Straight",
        "held_s": held / 15,
        "x": last["x"],
        "hit": what_it_hit(trial) if trial["outcome"] == "collision" else trial["outcome"],
    }


FENCE_PARTS = 4  # a fence is a row of at least this many parts at one x (scene/structures.rs)


def surface_distance(obstacle: dict, x: float, z: float) -> float:
    """Distance from (x, z) to an obstacle's footprint, m (negative inside a box)."""
    kind, o = next(iter(obstacle.items()))
    dx, dz = x - o["x"], z - o["z"]
    if kind == "Cylinder":
        return math.hypot(dx, dz) - o["radius"]
    yaw = math.radians(o["yaw_deg"])
    u = dx * math.cos(yaw) - dz * math.sin(yaw)
    w = dx * math.sin(yaw) + dz * math.cos(yaw)
    ou, ow = abs(u) - o["size_x"] / 2, abs(w) - o["size_z"] / 2
    return math.hypot(max(ou, 0), max(ow, 0)) if max(ou, ow) > 0 else max(ou, ow)


def extent(obstacle: dict, axis: str) -> tuple:
    """The obstacle's (low, high) along "x" or "z", m."""
    kind, o = next(iter(obstacle.items()))
    if kind == "Cylinder":
        half = o["radius"]
    else:
        yaw = math.radians(o["yaw_deg"])
        along, across = (o["size_x"], o["size_z"]) if axis == "x" else (o["size_z"], o["size_x"])
        half = 0.5 * (abs(along * math.cos(yaw)) + abs(across * math.sin(yaw)))
    return o[axis] - half, o[axis] + half


def fences(layout: dict) -> list:
    """Each fence's x, its faces (the x where its parts begin and end) and its way through
    (z low, z high): the widest free span across it."""
    rows = defaultdict(list)
    for o in layout["obstacles"]:
        rows[round(next(iter(o.values()))["x"], 4)].append(o)
    half = layout["width"] / 2
    out = []
    for x, parts in rows.items():
        if len(parts) < FENCE_PARTS:
            continue
        edges = sorted(extent(p, "z") for p in parts)
        spans = [(-half, edges[0][0])] + [(a[1], b[0]) for a, b in zip(edges, edges[1:])]
        spans.append((edges[-1][1], half))
        out.append({"x": x, "parts": parts, "way": max(spans, key=lambda s: s[1] - s[0]),
                    "face": min(extent(p, "x")[0] for p in parts),
                    "back": max(extent(p, "x")[1] for p in parts)})
    return sorted(out, key=lambda f: f["x"])


def what_it_hit(trial: dict) -> str:
    """Where a collision happened: at the edge of a fence's way, elsewhere on a fence, at a
    side wall (before a fence whose way lies across the corridor from it, or otherwise), or
    at another obstacle."""
    layout = trial.get("layout")
    if not layout:
        return "no layout in the trial"
    p = trial["trajectory"][-1]
    x, z = p["x"], p["z"]
    wall = layout["width"] / 2 - abs(z)
    near = min(layout["obstacles"], key=lambda o: surface_distance(o, x, z), default=None)
    rows = fences(layout)
    if near is None or wall < surface_distance(near, x, z):
        ahead = [f for f in rows if f["x"] > x - 0.5]
        if ahead and (sum(ahead[0]["way"]) / 2) * z < 0:
            return "side wall, the next fence's way across the corridor"
        return "side wall, otherwise"
    for f in rows:
        if any(part is near for part in f["parts"]):
            low, high = extent(near, "z")
            flank = min(abs(high - f["way"][0]), abs(low - f["way"][1])) < 1e-4
            return "fence, an edge of its way" if flank else "fence, away from its way"
    return "another obstacle"


APPROACH_M = 0.3  # the approach heading is read this far before a fence's face, m


def approaches(trial: dict) -> list:
    """|heading| (degrees) APPROACH_M before the face of each fence the flight went through."""
    path, out = trial["trajectory"], []
    for f in fences(trial.get("layout") or {"obstacles": [], "width": 0}):
        if not any(p["x"] > f["x"] + 0.5 for p in path):
            continue
        face = f["face"] - APPROACH_M
        for a, b in zip(path, path[1:]):
            if a["x"] < face <= b["x"]:
                out.append(abs(math.degrees(b["heading"])))
                break
    return out


RADIUS_M = 0.2  # the validation suites' drone


def way_clearances(trial: dict) -> list:
    """For each fence the flight went through, the least clearance from the drone's body to
    the edges of the fence's way while between its faces, m."""
    path, out = trial["trajectory"], []
    for f in fences(trial.get("layout") or {"obstacles": [], "width": 0}):
        low, high = f["way"]
        inside = [p["z"] for p in path if f["face"] <= p["x"] <= f["back"]]
        if inside and any(p["x"] > f["back"] for p in path):
            out.append(min(min(z - low, high - z) for z in inside) - RADIUS_M)
    return out


SIDE_M = (3.0, 1.0)  # the side taken is read this far before a fence's face, m
SIDE_DEG = 15.0  # ... at fences whose way's centre lies at least this far off straight ahead


def sides(trial: dict) -> dict:
    """Per distance of SIDE_M, for each fence the flight came that near whose way's centre
    lies SIDE_DEG or more off the line straight down the corridor: whether the drone heads
    to the way's side of that line."""
    path, out = trial["trajectory"], {d: [] for d in SIDE_M}
    for f in fences(trial.get("layout") or {"obstacles": [], "width": 0}):
        face, way = f["face"], sum(f["way"]) / 2
        for before in SIDE_M:
            for a, b in zip(path, path[1:]):
                if a["x"] < face - before <= b["x"]:
                    # A positive heading turns towards -z (the trajectories' convention).
                    bearing = math.degrees(math.atan2(b["z"] - way, face - b["x"]))
                    if abs(bearing) >= SIDE_DEG:
                        out[before].append(bearing * b["heading"] > 0)
                    break
    return out


def hits(failures: list) -> str:
    return ", ".join(f"{k} {n}" for k, n in Counter(f["hit"] for f in failures).most_common())


def counts(failures: list) -> str:
    end = [f["end_deg"] for f in failures]
    return (f"{len(failures)} failures: heading at the end within 45° {sum(d <= 45 for d in end)}, "
            f"45–90° {sum(45 < d <= 90 for d in end)}, past 90° {sum(d > 90 for d in end)} "
            f"(past 90° at some point {sum(f['max_deg'] > 90 for f in failures)}); "
            f"a turn held 1 s or more into it {sum(f['turning'] and f['held_s'] >= 1 for f in failures)}")


def main() -> None:
    flight = Path(sys.argv[1])
    suite = sys.argv[2] if len(sys.argv) > 2 else "draw3_clusters"
    groups = sys.argv[3:]
    failures, outcomes = [], Counter()
    failed_by = defaultdict(set)
    approach = defaultdict(list)
    side = defaultdict(lambda: defaultdict(list))
    margin = defaultdict(list)
    turned = defaultdict(dict)  # policy -> layout seed -> the most |heading| there, degrees
    for file in sorted((flight / "trials").glob(f"*__{suite}__*.json")):
        trial = json.loads(file.read_text())
        approach[trial["policy"]] += approaches(trial)
        margin[trial["policy"]] += way_clearances(trial)
        most = max(abs(math.degrees(p["heading"])) for p in trial["trajectory"])
        seed = trial["layout_seed"]
        turned[trial["policy"]][seed] = max(most, turned[trial["policy"]].get(seed, 0))
        for before, toward in sides(trial).items():
            side[trial["policy"]][before] += toward
        if trial["policy"] == "expert" or trial["outcome"] == "success":
            continue
        outcomes[trial["outcome"]] += 1
        failures.append((trial["policy"], failure(trial), seed))
        failed_by[trial["layout_seed"]].add(trial["policy"])
    for policy, degrees in sorted(approach.items()):
        if degrees:
            print(f"{policy}: {len(degrees)} fences gone through, |heading| {APPROACH_M} m before "
                  f"the face median {statistics.median(degrees):.0f}°, above 30° "
                  f"{sum(d > 30 for d in degrees) / len(degrees):.0%}")
    for policy, clear in sorted(margin.items()):
        if clear:
            print(f"{policy}: clearance in a fence's way median {statistics.median(clear):.2f} m, "
                  f"under 0.1 m in {sum(c < 0.1 for c in clear) / len(clear):.0%} of "
                  f"{len(clear)} ways")
    for policy, by_distance in sorted(side.items()):
        print(f"{policy}: heads to the side of a fence's way (way {SIDE_DEG:.0f}° or more off "
              "straight ahead) " + ", ".join(
                  f"{sum(v) / len(v):.0%} of {len(v)} at {d:g} m" for d, v in by_distance.items()
                  if v) + " before the face")
    if not failures:
        print(f"{flight}: no failures on {suite}")
        return
    walled = defaultdict(set)
    for policy, f, seed in failures:
        if f["hit"].startswith("side wall"):
            walled[policy].add(seed)
    for policy, seeds in sorted(walled.items()):
        print(f"{policy}: hit a side wall on {len(seeds)} layouts; there, the most |heading| of "
              + ", ".join(f"{p} {max(t[s] for s in seeds if s in t):.0f}° (past 90° on "
                          f"{sum(t[s] > 90 for s in seeds if s in t)})"
                          for p, t in sorted(turned.items()) if any(s in t for s in seeds)))
    every = [f for _, f, _ in failures]
    print(f"{suite}: " + counts(every) + "; " + ", ".join(f"{k} {n}" for k, n in outcomes.items()))
    print("what they hit: " + hits(every))
    for group in groups:
        mine = [f for p, f, _ in failures if group in p]
        print(f"  {group}: " + counts(mine) + "; what they hit: " + hits(mine))
    xs = [f["x"] for f in every]
    print(f"x at the end: {min(xs):.1f} to {max(xs):.1f} m, median {statistics.median(xs):.1f} m")
    per_layout = Counter(len(p) for p in failed_by.values())
    print(f"layouts failed by at least one student: {len(failed_by)}; by k students: "
          + ", ".join(f"{k}: {n}" for k, n in sorted(per_layout.items())))


if __name__ == "__main__":
    main()
