"""The kestrel 3D-CNN in PyTorch (CPU), as the speed reference for burn.

Same shapes as `bench learn` in kestrel: batch 50 of 15-frame clips, Conv3d 3x3x3 x8 twice,
2x2x2 max-pool, Conv3d 3x3x3 x16 twice, 2x2x2 max-pool, one linear layer on the latest time
step, 'same' padding, ReLU, Adam lr 0.005, cross-entropy. Not part of the tests.

    python bench/pytorch_3dcnn.py            # both sizes
    python bench/pytorch_3dcnn.py --threads 1 --inference-only
"""

import argparse
import time

import torch
from torch import nn


class Cnn3d(nn.Module):
    def __init__(self, height, width):
        super().__init__()
        conv = lambda i, o: nn.Conv3d(i, o, 3, padding=1)
        self.features = nn.Sequential(
            conv(1, 8), nn.ReLU(), conv(8, 8), nn.ReLU(),
            # kestrel drops the oldest frame of an odd count; PyTorch drops the newest
            # (same cost).
            nn.MaxPool3d(2),
            conv(8, 16), nn.ReLU(), conv(16, 16), nn.ReLU(),
            nn.MaxPool3d(2),
        )
        self.fc = nn.Linear(16 * (height // 4) * (width // 4), 3)

    def forward(self, x):  # x: [batch, clip, height, width]
        x = self.features(x.unsqueeze(1))
        return self.fc(x[:, :, -1].flatten(1))


def bench(height, width, steps, inference_only):
    model = Cnn3d(height, width)
    optim = torch.optim.Adam(model.parameters(), lr=0.005)
    loss_fn = nn.CrossEntropyLoss()
    x = torch.rand(50, 15, height, width)
    y = torch.randint(0, 3, (50,))
    elapsed = 0.0
    for step in range(0 if inference_only else steps + 1):
        start = time.perf_counter()
        optim.zero_grad()
        loss_fn(model(x), y).backward()
        optim.step()
        if step > 0:  # step 0 warms up
            elapsed += time.perf_counter() - start
    one = x[:1]
    with torch.no_grad():
        model(one)
        start = time.perf_counter()
        for _ in range(10):
            model(one)
        latency = (time.perf_counter() - start) / 10
    training = "–" if inference_only else f"{steps * 50 / elapsed:.1f}"
    print(f"3dcnn {width:>3}x{height:<3} {training:>9} samples/s training "
          f"{1e3 * latency:>9.1f} ms/clip inference")


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--inference-only", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"PyTorch {torch.__version__}, {torch.get_num_threads()} threads, batch 50")
    bench(30, 40, 6, args.inference_only)
    bench(120, 160, 2, args.inference_only)
