"""The kestrel 3D-CNNs in PyTorch (CPU), as the speed reference for burn.

Same shapes as `bench learn` in kestrel, batch 50 of 15-frame clips, Adam lr 0.005,
cross-entropy, ReLU after every convolution:

- `same`: Conv3d 3x3x3 x8 twice, 2x2x2 max-pool, Conv3d 3x3x3 x16 twice, 2x2x2 max-pool,
  one linear layer on the latest time step; 'same' padding (the thesis's network).
- `causal`: no temporal padding; Conv3d x8 twice, 2x2 max-pool in space and over pairs of
  neighbouring frames, Conv3d x16 twice dilated by 2 frames, 2x2 max-pool in space, one
  linear layer over the last two time steps (kestrel's default 3D-CNN). With `--sequence N`
  it is also trained on windows of N + 14 frames, N decisions per forward pass, as
  `train --sequence N` does; the rate is then in clip-equivalent samples/s.

Not part of the tests.

    python bench/pytorch_3dcnn.py                     # both forms, both sizes
    python bench/pytorch_3dcnn.py --threads 1 --inference-only
"""

import argparse
import time

import torch
from torch import nn
from torch.nn import functional as F


class Same3d(nn.Module):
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

    def forward(self, x):  # x: [batch, clip, height, width] -> [batch, 3]
        x = self.features(x.unsqueeze(1))
        return self.fc(x[:, :, -1].flatten(1))


class Causal3d(nn.Module):
    def __init__(self, height, width):
        super().__init__()
        conv = lambda i, o, d: nn.Conv3d(i, o, 3, padding=(0, 1, 1), dilation=(d, 1, 1))
        self.conv1, self.conv2 = conv(1, 8, 1), conv(8, 8, 1)
        self.conv3, self.conv4 = conv(8, 16, 2), conv(16, 16, 2)
        self.fc = nn.Linear(16 * 2 * (height // 4) * (width // 4), 3)

    @staticmethod
    def pool_space(x):
        b, c, t, h, w = x.shape
        x = F.max_pool2d(x.reshape(b, c * t, h, w), 2)
        return x.reshape(b, c, t, h // 2, w // 2)

    def sequence(self, x):  # [batch, frames, h, w] -> [batch, frames - 14, 3]
        x = F.relu(self.conv1(x.unsqueeze(1)))
        x = F.relu(self.conv2(x))
        x = self.pool_space(x)
        x = torch.maximum(x[:, :, 1:], x[:, :, :-1])
        x = F.relu(self.conv3(x))
        x = self.pool_space(F.relu(self.conv4(x)))
        steps = x.permute(0, 2, 1, 3, 4).flatten(2)
        return self.fc(torch.cat([steps[:, :-1], steps[:, 1:]], 2))

    def forward(self, x):  # [batch, 15, h, w] -> [batch, 3]
        return self.sequence(x)[:, -1]


def bench(form, height, width, steps, inference_only, sequence):
    model = (Same3d if form == "same" else Causal3d)(height, width)
    optim = torch.optim.Adam(model.parameters(), lr=0.005)
    loss_fn = nn.CrossEntropyLoss()
    windows = -(-50 // sequence) if sequence else 0
    if sequence:
        x = torch.rand(windows, sequence + 14, height, width)
        y = torch.randint(0, 3, (windows * sequence,))
    else:
        x = torch.rand(50, 15, height, width)
        y = torch.randint(0, 3, (50,))
    elapsed = 0.0
    for step in range(0 if inference_only else steps + 1):
        start = time.perf_counter()
        optim.zero_grad()
        logits = model.sequence(x).reshape(-1, 3) if sequence else model(x)
        loss_fn(logits, y).backward()
        optim.step()
        if step > 0:  # step 0 warms up
            elapsed += time.perf_counter() - start
    one = torch.rand(1, 15, height, width)
    with torch.no_grad():
        model(one)
        start = time.perf_counter()
        for _ in range(10):
            model(one)
        latency = (time.perf_counter() - start) / 10
    samples = windows * sequence if sequence else 50
    training = "–" if inference_only else f"{steps * samples / elapsed:.1f}"
    what = f"{form}, windows of {sequence}" if sequence else f"{form}, clips"
    print(f"3dcnn {what:<22} {width:>3}x{height:<3} {training:>9} samples/s training "
          f"{1e3 * latency:>9.1f} ms/clip inference")


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--inference-only", action="store_true")
    parser.add_argument("--cpu-only", action="store_true", help="only 40x30")
    parser.add_argument("--sequence", type=int, nargs="*", default=[25, 50, 100],
                        help="window sizes for causal sequence training")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"PyTorch {torch.__version__}, {torch.get_num_threads()} threads, batch 50")
    sizes = [(30, 40, 6)] if args.cpu_only else [(30, 40, 6), (120, 160, 2)]
    for height, width, steps in sizes:
        bench("same", height, width, steps, args.inference_only, 0)
        bench("causal", height, width, steps, args.inference_only, 0)
        for n in [] if args.inference_only else args.sequence:
            bench("causal", height, width, steps, False, n)
