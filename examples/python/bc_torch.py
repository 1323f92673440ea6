"""Behaviour cloning in PyTorch on a kestrel dataset, flown in kestrel's DroneEnv.

Trains the thesis's 3D-CNN (two 3x3x3 convolutions of 8, a 2x2x2 max-pool, two of 16, a
2x2x2 max-pool, a linear layer on the latest time step; Adam, batch 50, class-balanced
cross-entropy) on 15-frame clips of a recorded session, then flies it on test_1..4 and prints
the success rate and the mean farthest point per map in the format of the Rust report
(`trials` writes the same tables to summary.md; trial i uses start seed i, as there).

    pip install ./python torch
    cargo run --release --bin record -- --headless --policy teacher --minutes 20 --out data/teacher
    python examples/python/bc_torch.py --data data/teacher

Frames are shrunk by --downsample (default 4: 40x30, as the Rust `cpu` preset; 1 is the
thesis's 160x120, about 20x slower to train). The defaults are the `cpu` preset's: 1500
iterations at lr 0.001 (at the thesis's 0.005 the loss stayed at chance, 1.10, over the first
200 iterations on 40x30 frames, as burn's did; --lr 0.005 --downsample 1 --iterations 5000
is the thesis's Table 2).
Run from the repository root.
"""

import argparse
import time

import numpy as np
import torch
from torch import nn

import kestrel

CLIP = 15


class Thesis3d(nn.Module):
    """The thesis's 3D-CNN over [batch, 15, height, width] clips."""

    def __init__(self, height: int, width: int):
        super().__init__()
        conv = lambda i, o: nn.Conv3d(i, o, 3, padding=1)
        self.features = nn.Sequential(
            conv(1, 8), nn.ReLU(), conv(8, 8), nn.ReLU(), nn.MaxPool3d(2),
            conv(8, 16), nn.ReLU(), conv(16, 16), nn.ReLU(), nn.MaxPool3d(2),
        )
        self.fc = nn.Linear(16 * (height // 4) * (width // 4), 3)

    def forward(self, x):
        x = self.features(x.unsqueeze(1))
        return self.fc(x[:, :, -1].flatten(1))


def shrink(frames: np.ndarray, factor: int) -> np.ndarray:
    """Mean over factor x factor blocks, scaled to 0-1: [..., 120, 160] -> [..., 120/f, 160/f]."""
    *lead, h, w = frames.shape
    blocks = frames.reshape(*lead, h // factor, factor, w // factor, factor)
    return (blocks.mean(axis=(-3, -1)) / 255.0).astype(np.float32)


def clip_ends(data: kestrel.Recording) -> np.ndarray:
    """Indices of frames with 14 frames of the same episode before them."""
    starts = np.r_[0, np.flatnonzero(np.diff(data.episode)) + 1]
    first = np.zeros(len(data), dtype=np.int64)
    first[starts] = starts
    first = np.maximum.accumulate(first)
    return np.flatnonzero(np.arange(len(data)) - first >= CLIP - 1)


def train(args) -> Thesis3d:
    data = kestrel.read_dataset(args.data)
    frames = torch.from_numpy(shrink(data.frames, args.downsample))
    labels = torch.from_numpy(data.labels)
    ends = clip_ends(data)
    counts = np.bincount(data.labels[ends], minlength=3)
    print(f"{args.data}: {len(data)} frames, {len(ends)} clips, left/straight/right {counts.tolist()}")
    model = Thesis3d(frames.shape[1], frames.shape[2])
    optim = torch.optim.Adam(model.parameters(), lr=args.lr)
    # Balanced classes: turns are a quarter of the labels.
    weights = torch.tensor(counts.sum() / (3 * np.maximum(counts, 1)), dtype=torch.float32)
    loss_fn = nn.CrossEntropyLoss(weight=weights)
    rng = np.random.default_rng(args.seed)
    offsets = torch.arange(-CLIP + 1, 1)
    start = time.perf_counter()
    for it in range(1, args.iterations + 1):
        batch = torch.from_numpy(rng.choice(ends, size=args.batch))
        x = frames[batch[:, None] + offsets]
        loss = loss_fn(model(x), labels[batch])
        optim.zero_grad()
        loss.backward()
        optim.step()
        if it % 100 == 0 or it == args.iterations:
            rate = it * args.batch / (time.perf_counter() - start)
            print(f"iteration {it:>5}: loss {loss.item():.3f} ({rate:.0f} samples/s)")
    return model


def fly(model: Thesis3d, args) -> list:
    """(policy, map, outcome, farthest point) of --trials trials on each test map."""
    model.eval()
    results = []
    for i in range(1, 5):
        env = kestrel.DroneEnv(f"test_{i}", renderer="cpu", stack=True, frame_layout="chw")
        for trial in range(args.trials):
            obs, info = env.reset(seed=trial)
            while True:
                with torch.no_grad():
                    x = torch.from_numpy(shrink(obs["frame"], args.downsample))[None]
                    action = int(model(x).argmax())
                obs, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
            results.append(("3dcnn (PyTorch)", env.scene["name"], info["outcome"], info["farthest_x"]))
    return results


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, help="a session folder written by `record`")
    parser.add_argument("--iterations", type=int, default=1500)
    parser.add_argument("--batch", type=int, default=50)
    parser.add_argument("--lr", type=float, default=0.001)
    parser.add_argument("--downsample", type=int, default=4, choices=[1, 2, 4, 8])
    parser.add_argument("--trials", type=int, default=10, help="trials per test map")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's choice)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.manual_seed(args.seed)
    if args.threads:
        torch.set_num_threads(args.threads)
    model = train(args)
    print()
    print(kestrel.summary(fly(model, args)))


if __name__ == "__main__":
    main()
