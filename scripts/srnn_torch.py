#!/usr/bin/env python3
"""PyTorch's training step of the S-RNN that `cargo bench --bench train -- srnn` times.

The same graph as crates/daelstm-core/src/model/srnn.rs: five nodes (right leg, left leg,
torso, left arm, right arm), a temporal edge LSTM per node kind, a spatial edge LSTM per edge
kind, and per node kind a ReLU encoder, a node LSTM and a read-out. Batch 16 windows of 75
frames, Human3.6M's node widths. One step is eq. 2's forward, backward and Adam.

  /work/torch-venv/bin/python scripts/srnn_torch.py --node 128   # the cpu preset
  /work/torch-venv/bin/python scripts/srnn_torch.py --node 256   # the paper's sizes

Prints one JSON line: the median, min and max seconds of --reps steps after one warm-up.
PyTorch is not a dependency of the project: python3 -m venv DIR && DIR/bin/pip install torch.
"""
import argparse
import json
import statistics
import time

import torch
import torch.nn as nn

NODES = [8, 8, 18, 10, 10]
KIND = [2, 2, 0, 1, 1]  # leg, leg, torso, arm, arm
EDGES = [(2, 3, 0), (2, 4, 0), (2, 1, 1), (2, 0, 1), (3, 4, 2), (1, 0, 3)]
TOUCHING = [[0, 1], [0, 2], [1, 3]]
SPATIAL = [(0, 1), (0, 2), (1, 1), (2, 2)]


class Srnn(nn.Module):
    def __init__(self, edge, node):
        super().__init__()
        self.width = [max(NODES[n] for n in range(5) if KIND[n] == k) for k in range(3)]
        w = self.width
        lstm = lambda i, h: nn.LSTM(i, h, batch_first=True)
        self.temporal = nn.ModuleList([lstm(w[k], edge) for k in range(3)])
        self.spatial = nn.ModuleList([lstm(w[a] + w[b], edge) for a, b in SPATIAL])
        self.encoder = nn.ModuleList([nn.Linear(w[k] + 3 * edge, node) for k in range(3)])
        self.node = nn.ModuleList([lstm(node, node) for _ in range(3)])
        self.output = nn.ModuleList([nn.Linear(node, w[k]) for k in range(3)])
        starts = [sum(NODES[:n]) for n in range(5)]
        self.slices = [slice(s, s + n) for s, n in zip(starts, NODES)]

    def forward(self, poses):
        b, t, _ = poses.shape
        x = []
        for n in range(5):
            f = poses[:, :, self.slices[n]]
            pad = self.width[KIND[n]] - NODES[n]
            x.append(torch.cat([f, f.new_zeros(b, t, pad)], 2) if pad else f)
        temporal = [self.temporal[KIND[n]](x[n])[0] for n in range(5)]
        spatial = [self.spatial[k](torch.cat([x[a], x[c]], 2))[0] for a, c, k in EDGES]
        out = []
        for n in range(5):
            k = KIND[n]
            inputs = [x[n], temporal[n]]
            for kind in TOUCHING[k]:
                inputs.append(sum(s for (a, c, e), s in zip(EDGES, spatial)
                                  if e == kind and n in (a, c)))
            h = self.node[k](torch.relu(self.encoder[k](torch.cat(inputs, 2))))[0]
            out.append(self.output[k](h)[:, :, :NODES[n]])
        return torch.cat(out, 2)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", type=int, default=128, help="node LSTM and encoder units")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--frames", type=int, default=75)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--threads", type=int, default=0, help="torch threads; 0 keeps its default")
    a = ap.parse_args()
    if a.threads:
        torch.set_num_threads(a.threads)
    torch.manual_seed(11)
    model = Srnn(2 * a.node, a.node).train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    x = torch.rand(a.batch, a.frames, sum(NODES))

    def step():
        opt.zero_grad()
        loss = (model(x[:, :-1]) - x[:, 1:]).pow(2).sum(2).mean()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
        opt.step()

    step()
    times = []
    for _ in range(a.reps):
        start = time.perf_counter()
        step()
        times.append(time.perf_counter() - start)
    med = statistics.median(times)
    print(json.dumps({"mode": "srnn-train", "node": a.node, "edge": 2 * a.node,
                      "batch": a.batch, "frames": a.frames, "threads": torch.get_num_threads(),
                      "seconds_median": med, "seconds_min": min(times),
                      "seconds_max": max(times), "steps_per_s": 1 / med}))


if __name__ == "__main__":
    main()
