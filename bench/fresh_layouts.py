"""Closed-loop success on fresh generator layouts, and where a student parts from the teacher.

Flies each policy over COUNT layouts of a generator scene (episode seeds FIRST ... FIRST+COUNT-1,
the layouts `record --seed FIRST --perturb-rate 0` draws, in no scene file and in no training
round), asking the teacher at every step what it would do in the student's place. Prints, per
policy: the episodes that reached the goal, the median farthest point of the failures, how much
it turns (the share of steps it turns on, beside the teacher's share in the same states, and how
many of its turns start right after a turn the other way), and the teacher's commands against
the student's over every visited state (rows: teacher).

    python bench/fresh_layouts.py [--first 700000] [--count 100] POLICY...

Needs the Python package (`pip install ./python`); run from the repository root.
"""

import argparse
import statistics

import kestrel

COMMANDS = ("left", "straight", "right")
STRAIGHT = 1


def fly(spec: str, scene: str, first: int, count: int) -> None:
    env = kestrel.DroneEnv(scene)
    student, teacher = kestrel.policy(spec), kestrel.policy("teacher")
    reached, failed_at = 0, []
    confusion = [[0] * 3 for _ in range(3)]
    turns = flips = 0
    for seed in range(first, first + count):
        env.reset(seed=seed)
        student.reset()
        teacher.reset()
        previous = STRAIGHT
        while True:
            action = student.act(env)
            confusion[teacher.act(env)][action] += 1
            if action != STRAIGHT and action != previous:
                turns += 1
                flips += previous != STRAIGHT
            previous = action
            _, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        if info["outcome"] == "success":
            reached += 1
        else:
            failed_at.append(info["farthest_x"])
    far = f", failures at median x = {statistics.median(failed_at):.1f} m" if failed_at else ""
    print(f"{spec}: {reached}/{count} reached the goal{far}")
    steps = max(sum(map(sum, confusion)), 1)
    turning = sum(row[a] for row in confusion for a in (0, 2)) / steps
    teacher_turning = (sum(confusion[0]) + sum(confusion[2])) / steps
    print(
        f"  turns on {100 * turning:.1f} % of steps (the teacher in its place: "
        f"{100 * teacher_turning:.1f} %); {100 * flips / max(turns, 1):.0f} % of its "
        f"{turns} turns start right after a turn the other way"
    )
    for command, row in zip(COMMANDS, confusion):
        total = max(sum(row), 1)
        cells = " / ".join(f"{100 * n / total:.0f}" for n in row)
        print(f"  teacher {command:8} -> student left / straight / right: {cells} %")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policies", nargs="+", metavar="POLICY", help="e.g. 3dcnn:assets/models/3dcnn")
    parser.add_argument("--scene", default="scenes/train.ron", help="generator scene")
    parser.add_argument("--first", type=int, default=700000, help="first episode seed")
    parser.add_argument("--count", type=int, default=100, help="layouts per policy")
    args = parser.parse_args()
    for spec in args.policies:
        fly(spec, args.scene, args.first, args.count)


if __name__ == "__main__":
    main()
