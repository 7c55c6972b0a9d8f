#!/usr/bin/python3
"""Speed distribution of a dataset's egos at their pieces' current frames.

    scripts/piece_speeds.py all.tpds [more.tpds ...] [--subset all|train|test]

Reads `trajpred dataset` files (.tpds, docs/DATASET.md) and prints, per file, the ego's speed
at each piece's current frame t in m/s: the distance between its last two history points
(t - 0.2 s and t) over 0.2 s; and the ego's lateral motion over its 3 s history, |x(t) -
x(t - 3 s)| in feet (median and p90). These are the inputs the models see, piece for piece, so
the same figures describe any source (NGSIM or SUMO) alike. "egos" counts the vehicles with at
least one piece. Needs numpy.
"""
import argparse
import json
import struct
import sys

import numpy as np

FT_TO_M = 0.3048
EGO_SLOT = 4  # slot 5, 0-based
POINTS = 16


def read_pieces(path):
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != b"TRAJPDS\n":
        raise SystemExit(f"piece_speeds.py: {path} is not a trajpred dataset file")
    header_len = struct.unpack_from("<Q", data, 16)[0]
    header = json.loads(data[24:24 + header_len])
    n = header["pieces"]
    at = 24 + header_len
    records = np.frombuffer(data, "<i4", n * 15, at).reshape(n, 15)
    at += n * 15 * 4
    scenes = np.frombuffer(data, "<f4", n * 288, at).reshape(n, 9, POINTS, 2)
    return records, scenes


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("datasets", nargs="+")
    p.add_argument("--subset", choices=("all", "train", "test"), default="all")
    args = p.parse_args()
    print("| dataset | pieces | egos | mean | min | p10 | median | p90 | max | < 8 m/s | "
          "8-22 m/s | >= 22 m/s | lateral 3 s p50 / p90 (ft) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for path in args.datasets:
        records, scenes = read_pieces(path)
        keep = np.ones(len(records), bool) if args.subset == "all" else \
            records[:, 5] == (1 if args.subset == "test" else 0)
        ego = scenes[keep, EGO_SLOT].astype(np.float64)
        step = ego[:, -1] - ego[:, -2]
        v = np.hypot(step[:, 0], step[:, 1]) * FT_TO_M / 0.2
        lateral = np.abs(ego[:, -1, 0] - ego[:, 0, 0])
        egos = len({tuple(r) for r in records[keep, :3]})
        if len(v) == 0:
            print(f"| {path} | 0 | 0 |" + " |" * 10)
            continue
        p10, p50, p90 = np.percentile(v, [10, 50, 90])
        print(f"| {path} | {len(v)} | {egos} | {v.mean():.1f} | {v.min():.1f} | {p10:.1f} | "
              f"{p50:.1f} | {p90:.1f} | {v.max():.1f} | {np.mean(v < 8):.0%} | "
              f"{np.mean((v >= 8) & (v < 22)):.0%} | {np.mean(v >= 22):.0%} | "
              f"{np.median(lateral):.2f} / {np.percentile(lateral, 90):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
