#!/usr/bin/python3
"""Training speed of trajpred beside PyTorch 1.13, same architectures, batch and pieces.

Runs build/release/bench/train_bench (which also dumps its synthetic pieces), then times
PyTorch's training step (forward, paper loss, backward, Adam) on the same pieces in the same
order, and prints one Markdown table. Usage (from the repository root, Debian's python3):

    /usr/bin/python3 bench/train_bench.py [--batches 1000] [--build build/release]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "reference"))
from trajpred_ref import TrajPred, paper_loss  # noqa: E402

PIECES = 33705
ARCHS = ["cnn_lstm", "fc_lstm", "interaction_only", "vanilla_lstm"]


def torch_ms_per_batch(arch, scenes, futures, order, batch, batches, threads):
    torch.set_num_threads(threads)
    torch.manual_seed(1)
    model = TrajPred(arch)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)

    def step(b):
        idx = order[(b * batch) % (len(order) - batch):][:batch]
        opt.zero_grad()
        paper_loss(model(scenes[idx]), futures[idx]).backward()
        opt.step()

    for b in range(20):
        step(b)
    start = time.perf_counter()
    for b in range(batches):
        step(b)
    return (time.perf_counter() - start) / batches * 1e3


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batches", type=int, default=1000)
    ap.add_argument("--build", default="build/release")
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--threads", type=int, default=1, help="PyTorch intra-op threads")
    args = ap.parse_args()
    binary = os.path.join(args.build, "bench", "train_bench")
    if not os.path.exists(binary):
        sys.exit(f"train_bench.py: {binary} is not built; build it with "
                 "`cmake --build --preset release --target train_bench`")
    with tempfile.TemporaryDirectory() as tmp:
        dump = os.path.join(tmp, "pieces.bin")
        out = subprocess.run([binary, "--pieces", str(PIECES),
                              "--batch", str(args.batch), "--batches", str(args.batches), "--dump", dump],
                             check=True, capture_output=True, text=True).stdout
        ours = {r["arch"]: r for r in map(json.loads, out.splitlines())}
        raw = open(dump, "rb").read()
    data = torch.frombuffer(bytearray(raw), dtype=torch.float32)
    scenes = data[:PIECES * 288].reshape(PIECES, 9, 16, 2)
    futures = data[PIECES * 288:].reshape(PIECES, 10, 2)
    order = torch.randperm(PIECES, generator=torch.Generator().manual_seed(1))
    per_epoch = (PIECES + args.batch - 1) // args.batch
    print(f"{args.batches} timed batches of {args.batch} (after 20 warm-up), {PIECES} pieces "
          f"= {per_epoch} batches per epoch; epoch and 20-epoch times extrapolated from them.\n")
    print(f"| model | trajpred ms/batch (1 thread) | PyTorch ms/batch ({args.threads} thread(s)) | "
          "trajpred 20 epochs | PyTorch 20 epochs | speed-up |")
    print("|---|---|---|---|---|---|")
    for arch in ARCHS:
        t = torch_ms_per_batch(arch, scenes, futures, order, args.batch, args.batches, args.threads)
        o = ours[arch]["ms_per_batch"]
        print(f"| {arch} | {o:.3f} | {t:.2f} | {o * per_epoch * 20 / 1e3:.0f} s | "
              f"{t * per_epoch * 20 / 60e3:.1f} min | {t / o:.1f}× |")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
