#!/usr/bin/python3
"""Concatenates trajpred dataset files, keeping every piece's train/test side.

    scripts/merge_datasets.py --out mixed.tpds real.tpds simulated.tpds
    scripts/merge_datasets.py --out slow.tpds --speed=0-20 simulated.tpds

Each input keeps its own split, so a model trained on the result has seen only the inputs'
training pieces, and `trajpred evaluate --dataset=real.tpds` of that model judges real.tpds's
own held-out vehicles (the in-sample guard agrees: the weights record their training egos by
source). --speed=LO-HI keeps only the pieces whose ego's speed at the current frame (the
distance between its last two history points over 0.2 s, as scripts/piece_speeds.py
computes it) is in [LO, HI) m/s, to evaluate a model on one speed range. This is how a mix of sources is built when they need different `trajpred dataset`
flags (the NGSIM chunk's --frames=-540 would cut a SUMO run to its first 54 s). Sources are
listed once (by SHA-256) and the pieces' source indices renumbered; the header's options
record the merge and each input's options as "input<k>.<option>". The file format is
docs/DATASET.md's (version 1); `trajpred train` and `evaluate` read the result as any other.
"""
import argparse
import array
import hashlib
import math
import json
import struct
import sys

MAGIC = b"TRAJPDS\n"
PIECE_INTS = 15
SCENE_FLOATS = 288
FUTURE_FLOATS = 20
FT_TO_M = 0.3048


def ego_speed(scene):
    """The ego's (slot 5) speed at the current frame in m/s, from one scene's 288 floats."""
    f = array.array("f")
    f.frombytes(scene)
    if sys.byteorder != "little":
        f.byteswap()
    at = 4 * 32 + 2 * 14  # slot 5, history points 15 and 16
    return math.hypot(f[at + 2] - f[at], f[at + 3] - f[at + 1]) * FT_TO_M / 0.2


def read(path):
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != MAGIC or struct.unpack_from("<II", data, 8) != (1, 0):
        raise SystemExit(f"merge_datasets.py: {path} is not a version 1 trajpred dataset")
    if hashlib.sha256(data[:-64]).hexdigest().encode() != data[-64:]:
        raise SystemExit(f"merge_datasets.py: {path}: checksum mismatch")
    header_len = struct.unpack_from("<Q", data, 16)[0]
    header = json.loads(data[24:24 + header_len])
    n = header["pieces"]
    at = 24 + header_len
    records = [list(struct.unpack_from(f"<{PIECE_INTS}i", data, at + i * PIECE_INTS * 4))
               for i in range(n)]
    at += n * PIECE_INTS * 4
    scenes = data[at:at + n * SCENE_FLOATS * 4]
    at += n * SCENE_FLOATS * 4
    futures = data[at:at + n * FUTURE_FLOATS * 4]
    return header, records, scenes, futures


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True)
    p.add_argument("--speed", help="LO-HI: keep the pieces whose ego speed is in [LO, HI) m/s")
    p.add_argument("inputs", nargs="+")
    args = p.parse_args()
    sources, records, scenes, futures = [], [], [], []
    options = {"builder": "scripts/merge_datasets.py"}
    lo, hi = -math.inf, math.inf
    if args.speed:
        try:
            lo, hi = (float(v) if v else d for v, d in zip(args.speed.split("-"),
                                                             (-math.inf, math.inf)))
        except ValueError:
            raise SystemExit(f"merge_datasets.py: --speed: expected LO-HI, got {args.speed!r}")
        options["speed_m_s"] = args.speed
    inputs_sha = []
    for k, path in enumerate(args.inputs, 1):
        header, recs, sc, fu = read(path)
        inputs_sha.append(header.get("pieces_sha256", ""))
        for key, value in header["options"].items():
            options[f"input{k}.{key}"] = value
        index = []
        for s in header["sources"]:
            known = [i for i, t in enumerate(sources) if t["sha256"] == s["sha256"]]
            if not known:
                sources.append({"path": s["path"], "sha256": s["sha256"]})
            index.append(known[0] if known else len(sources) - 1)
        for i, r in enumerate(recs):
            scene = sc[i * SCENE_FLOATS * 4:(i + 1) * SCENE_FLOATS * 4]
            if args.speed and not lo <= ego_speed(scene) < hi:
                continue
            r[0] = index[r[0]]
            records.append(r)
            scenes.append(scene)
            futures.append(fu[i * FUTURE_FLOATS * 4:(i + 1) * FUTURE_FLOATS * 4])
    options["inputs_pieces_sha256"] = ",".join(inputs_sha)
    body = b"".join(struct.pack(f"<{PIECE_INTS}i", *r) for r in records) + b"".join(scenes) \
        + b"".join(futures)
    n = len(records)
    train = sum(1 for r in records if r[5] == 0)
    header = {"format": "trajpred-dataset", "future_floats": FUTURE_FLOATS, "options": options,
              "pieces": n, "pieces_sha256": hashlib.sha256(body).hexdigest(),
              "scene_floats": SCENE_FLOATS, "sources": sources, "test": n - train,
              "train": train, "units": "ft", "version": 1}
    text = json.dumps(header, separators=(",", ":"), sort_keys=True).encode()
    out = MAGIC + struct.pack("<IIQ", 1, 0, len(text)) + text + body
    out += hashlib.sha256(out).hexdigest().encode()
    with open(args.out, "wb") as f:
        f.write(out)
    print(f"{n} pieces (train {train}, test {n - train}) from {len(args.inputs)} files, "
          f"{len(sources)} sources, written to {args.out}, pieces SHA-256 {header['pieces_sha256']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
