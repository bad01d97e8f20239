"""`actflex train-decoder`: train the part segmenter on sheets of learn/sheets.py and write it as
an ONNX file for drawing/segmenter.py.

The network is a small U-Net that labels each pixel of a sheet seen at 320 px: background
(paper, text, lines, tables, everything that is not a part), a part's inside, or a part's
border with another part (so that identical copies drawn touching come apart). It needs PyTorch
(`pip install '.[train]'`); the service runs the ONNX file with onnxruntime alone.

Reproducible: the sheets come from one seed, the network's initial weights and batches from
another, and PyTorch runs on a fixed number of threads.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from app.llm.symbolic.drawing.learn.sheets import make_sheet

CROP = 192  # px: training crops; the network is convolutional and runs on any size
BACKGROUND, INSIDE, BORDER = 0, 1, 2


def labels_of(ids: np.ndarray) -> np.ndarray:
    """Per-pixel classes from an instance map: a part pixel next to another part is border
    (a line two pixels wide, one on each side); next to paper it is still inside."""
    out = np.where(ids > 0, INSIDE, BACKGROUND).astype(np.uint8)
    out[_touches_other_part(ids)] = BORDER
    return out


def _touches_other_part(ids: np.ndarray) -> np.ndarray:
    """Pixels with a different, non-zero part id among their 3x3 neighbours."""
    h, w = ids.shape
    padded = np.pad(ids, 1)
    hit = np.zeros((h, w), bool)
    for dy in range(3):
        for dx in range(3):
            n = padded[dy:dy + h, dx:dx + w]
            hit |= (n > 0) & (n != ids) & (ids > 0)
    return hit


def _sheet(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """One sheet and its labels, from its own seed."""
    img, ids = make_sheet(np.random.default_rng(seed))
    return img, labels_of(ids)


def build_sheets(count: int, seed: int, workers: int = 2) -> list[tuple[np.ndarray, np.ndarray]]:
    """`count` sheets with labels, made by `workers` processes."""
    seeds = [seed * 1_000_003 + i for i in range(count)]
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(_sheet, seeds, chunksize=16))


def _network():
    """The U-Net: four scales, 16 to 96 channels, three classes out."""
    import torch
    from torch import nn

    def block(cin: int, cout: int) -> nn.Sequential:
        return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1), nn.BatchNorm2d(cout),
                             nn.ReLU(inplace=True), nn.Conv2d(cout, cout, 3, padding=1),
                             nn.BatchNorm2d(cout), nn.ReLU(inplace=True))

    class UNet(nn.Module):
        def __init__(self, widths=(16, 32, 48, 64, 96)):
            super().__init__()
            self.down = nn.ModuleList()
            cin = 3
            for w in widths:
                self.down.append(block(cin, w))
                cin = w
            self.up = nn.ModuleList()
            self.merge = nn.ModuleList()
            for w_skip in reversed(widths[:-1]):
                self.up.append(nn.Conv2d(cin, w_skip, 1))
                self.merge.append(block(2 * w_skip, w_skip))
                cin = w_skip
            self.head = nn.Conv2d(cin, 3, 1)

        def forward(self, x):
            skips = []
            for i, layer in enumerate(self.down):
                x = layer(x if i == 0 else nn.functional.max_pool2d(x, 2))
                skips.append(x)
            for up, merge, skip in zip(self.up, self.merge, reversed(skips[:-1]), strict=True):
                x = nn.functional.interpolate(up(x), scale_factor=2.0, mode="nearest")
                x = merge(torch.cat([x, skip], 1))
            return self.head(x)

    return UNet()


def _batch(sheets, rng: np.random.Generator, size: int):
    """Random crops with flips, channel shuffles and the odd inversion, as tensors."""
    import torch

    xs, ys = [], []
    for _ in range(size):
        img, lab = sheets[int(rng.integers(len(sheets)))]
        h, w = lab.shape
        ph, pw = max(0, CROP - h), max(0, CROP - w)
        if ph or pw:
            img = np.pad(img, ((0, ph), (0, pw), (0, 0)), mode="edge")
            lab = np.pad(lab, ((0, ph), (0, pw)))
        y0 = int(rng.integers(img.shape[0] - CROP + 1))
        x0 = int(rng.integers(img.shape[1] - CROP + 1))
        x = img[y0:y0 + CROP, x0:x0 + CROP].astype(np.float32) / 255.0
        y = lab[y0:y0 + CROP, x0:x0 + CROP]
        if rng.random() < 0.5:
            x, y = x[:, ::-1], y[:, ::-1]
        x = x[..., rng.permutation(3)]  # colours are names to read later, not cues to parts
        if rng.random() < 0.1:
            x = 1.0 - x
        xs.append(np.ascontiguousarray(x.transpose(2, 0, 1)) - 0.5)
        ys.append(np.ascontiguousarray(y))
    return torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(ys).astype(np.int64))


def train(out: Path, sheets: int = 2400, steps: int = 2200, batch: int = 12, seed: int = 0,
          threads: int = 2, log=print) -> dict:
    """Make the sheets, fit the network and write it to `out` as ONNX; returns the figures."""
    try:
        import torch
    except ImportError as exc:  # the service itself never needs it
        raise SystemExit("training needs PyTorch: pip install '.[train]'") from exc
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    data = build_sheets(sheets, seed)
    log(f"{len(data)} sheets in {time.perf_counter() - start:.0f} s")
    net = _network()
    opt = torch.optim.AdamW(net.parameters(), lr=3e-3, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=3e-3, total_steps=steps)
    weights = torch.tensor([1.0, 1.0, 6.0])
    losses = []
    for step in range(steps):
        x, y = _batch(data, rng, batch)
        loss = torch.nn.functional.cross_entropy(net(x), y, weight=weights)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        losses.append(float(loss.detach()))
        if step % 50 == 0 or step == steps - 1:
            log(f"step {step}: loss {np.mean(losses[-50:]):.4f} "
                f"({time.perf_counter() - start:.0f} s)")
    export(net, out)
    return {"sheets": len(data), "steps": steps, "loss": float(np.mean(losses[-50:])),
            "seconds": time.perf_counter() - start, "bytes": out.stat().st_size}


def export(net, out: Path) -> None:
    """Write the network as ONNX with free height and width (multiples of 16)."""
    import torch

    net.eval()
    example = torch.zeros(1, 3, 320, 320)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(net, (example,), str(out), input_names=["sheet"], output_names=["logits"],
                      dynamic_axes={"sheet": {2: "h", 3: "w"}, "logits": {2: "h", 3: "w"}},
                      opset_version=17, dynamo=False)
