#!/usr/bin/python3
"""Checks that shipped weights files are what the current tree makes from their own record.

    scripts/check_shipped_weights.py [--trajpred build/release/train/trajpred]
        [--data ../shared/data/ngsim] [models/vanilla_lstm_us101.safetensors ...]

For each weights file (default: every models/*.safetensors): rebuilds its dataset with
`trajpred dataset` from the metadata's `dataset_options` and `dataset_sources` (each source found
under --data by its recorded path or file name, its SHA-256 checked first), checks that the
dataset's SHA-256 is the recorded `dataset_sha256`, retrains with `trajpred train` and the
recorded options, and compares the two files: every tensor byte for byte (dtype, shape, bytes)
and every metadata key, both ways, except the keys of UNREPRODUCIBLE.

Prints one line per file, "identical" or its first difference (and, with --all_differences,
every one), and exits 1 when a file differs, 2 when a file cannot be checked (no record to
rebuild it from, a source missing or not the recorded one) or the tools fail. Datasets built by
`trajpred merge` are not rebuilt (their record names input datasets, not tracks): so the
pre-trained weights under models/pretrained/ (merged SUMO corridors; docs/RESULTS.md says how
they were made) are not among the defaults. A fine-tuned file is retrained from its init, found
by the recorded SHA-256 among the weights files beside it or under their subfolders.

Training is deterministic (model/training/trainer.h): single-threaded, seeded, the same bytes
from the same binary, dataset and options. Two things make bytes depend on more than the tree:
the compiler flags of Eigen's training code (the release preset; `native` builds train with
other rounding), and the forward kernel chosen at run time for the validation and test RMSE
(TRAJPRED_ISA), which decides early stopping's epoch when two epochs' scores are that close.
The improved-recipe cnn_lstm shipped on 2026-12-21 is not reproduced even by its own commit on
the current machine (docs/results/2026-12-22-kfold-rerun.md).
"""
import argparse
import glob
import hashlib
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile

# Metadata that no retrain can reproduce, with why.
UNREPRODUCIBLE = {
    "training_seconds": "wall time of the training run, which depends on the machine and its load",
    "trainer_commit": "the commit of the binary that trains: the current tree's, not the one "
                      "the file was made at (printed for the record)",
}

# The dataset options that are not `trajpred dataset` flags but constants of the builder; a
# record whose value differs was made by a builder this tree does not have.
BUILDER_CONSTANTS = {"builder": "trajpred dataset", "half_window_frames": "130", "units": "ft"}
# Options recorded by name but given by a differently named flag.
DATASET_FLAG_OF = {"sumo_median_y_m": "sumo_median_y", "sumo_lane_width_m": "sumo_lane_width"}
DATASET_FLAGS = {"lanes", "frames", "egos", "stride", "split", "test_fraction", "seed",
                 "neighbours", "min_neighbours", "location", "strict", "sumo_median_y",
                 "sumo_lane_width"}
# Training options recorded by a weights file, by the flag that sets each. A key missing from an
# older file's record takes the flag's default, which is what the older trainer ran with.
TRAIN_FLAG_OF = {"recipe": "recipe", "epochs": "epochs", "batch": "batch", "lr": "lr",
                 "seed": "seed", "validation_fraction": "validation",
                 "early_stopping": "early_stopping", "weight_decay": "weight_decay",
                 "mirror": "mirror", "neighbour_noise_ft": "neighbour_noise",
                 "output_base": "output_base", "frozen": "freeze", "lr_scale": "lr_scale"}


class CannotCheck(Exception):
    """The file's record does not say enough to rebuild it, or an input is not the recorded one."""


class MissingSource(CannotCheck):
    """A recorded source is not under --data."""


def read_safetensors(path):
    """(tensors {name: (dtype, shape, bytes)}, metadata {key: value}) of a safetensors file."""
    with open(path, "rb") as f:
        data = f.read()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8:8 + n])
    body = data[8 + n:]
    metadata = header.pop("__metadata__", {})
    tensors = {}
    for name, t in header.items():
        begin, end = t["data_offsets"]
        tensors[name] = (t["dtype"], tuple(t["shape"]), body[begin:end])
    return tensors, metadata


def sha256_of(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def find_source(data_dir, recorded):
    for candidate in (os.path.join(data_dir, recorded),
                      os.path.join(data_dir, os.path.basename(recorded))):
        if os.path.isfile(candidate):
            return candidate
    raise MissingSource(f"source '{recorded}' is not under {data_dir}")


def dataset_command(trajpred, metadata, data_dir, out, report):
    """The `trajpred dataset` command line that rebuilds the file's dataset."""
    if "dataset_options" not in metadata or "dataset_sources" not in metadata:
        raise CannotCheck("no dataset_options or dataset_sources in the metadata")
    options = json.loads(metadata["dataset_options"])
    if options.get("builder") != BUILDER_CONSTANTS["builder"]:
        raise CannotCheck(f"dataset built by '{options.get('builder')}', which this script does "
                          "not rebuild")
    flags = []
    for key, value in sorted(options.items()):
        if key in BUILDER_CONSTANTS:
            if value != BUILDER_CONSTANTS[key]:
                raise CannotCheck(f"dataset option {key}={value}: this tree's builder has "
                                  f"{BUILDER_CONSTANTS[key]}")
            continue
        if key == "source_formats":
            continue
        flag = DATASET_FLAG_OF.get(key, key)
        if flag not in DATASET_FLAGS:
            raise CannotCheck(f"dataset option '{key}' is no flag of trajpred dataset")
        flags.append(f"--{flag}={value}")
    sources = json.loads(metadata["dataset_sources"])
    if "sumo_median_y_m" in options and "source_formats" not in options:
        raise CannotCheck("a dataset with SUMO FCD sources that does not record which they are")
    formats = options.get("source_formats", ",".join(["ngsim"] * len(sources))).split(",")
    # trajpred dataset reads the --ngsim files first, then the --sumo_fcd ones.
    if len(formats) != len(sources) or formats != sorted(formats):
        raise CannotCheck(f"source formats {formats} are not the order trajpred dataset reads")
    inputs = {"ngsim": [], "sumo_fcd": []}
    for source, kind in zip(sources, formats):
        path = find_source(data_dir, source["path"])
        if sha256_of(path) != source["sha256"]:
            raise CannotCheck(f"source {path} is not the recorded one (SHA-256 "
                              f"{source['sha256']})")
        inputs[kind].append(os.path.abspath(path))
    command = [trajpred, "dataset", f"--out={out}", f"--report={report}"] + flags
    for kind, paths in inputs.items():
        if paths:
            command.append(f"--{kind}=" + ",".join(paths))
    return command


def train_command(trajpred, metadata, dataset, out):
    if "architecture" not in metadata:
        raise CannotCheck("no architecture in the metadata")
    command = [trajpred, "train", f"--dataset={dataset}", f"--arch={metadata['architecture']}",
               f"--out={out}", "--quiet"]
    for key, flag in TRAIN_FLAG_OF.items():
        if key in metadata:
            command.append(f"--{flag}={metadata[key]}")
    return command


def place_init(metadata, models_dir, work):
    """A fine-tuned file's starting weights, found by their SHA-256 among the weights files
    under models_dir (subfolders included) and copied into `work` under the path its record
    names, so that the retrain records the same init; returns that path."""
    want = metadata["init_sha256"]
    recorded = json.loads(metadata.get("init", "{}")).get("path", "init.safetensors")
    if os.path.isabs(recorded) or ".." in recorded.split("/"):
        recorded = os.path.basename(recorded)
    for candidate in sorted(glob.glob(os.path.join(models_dir, "**", "*.safetensors"),
                                      recursive=True)):
        if sha256_of(candidate) == want:
            target = os.path.join(work, recorded)
            os.makedirs(os.path.dirname(target) or work, exist_ok=True)
            shutil.copyfile(candidate, target)
            return recorded
    raise CannotCheck(f"the init (SHA-256 {want}) is not among the weights under {models_dir}")


def differences(shipped, retrained):
    """Every difference between two read files, tensors first, as lines."""
    out = []
    (st, sm), (rt, rm) = shipped, retrained
    for name in sorted(set(st) | set(rt)):
        if name not in rt:
            out.append(f"tensor {name}: only in the shipped file")
        elif name not in st:
            out.append(f"tensor {name}: only in the retrained file")
        elif st[name][:2] != rt[name][:2]:
            out.append(f"tensor {name}: {st[name][:2]} shipped, {rt[name][:2]} retrained")
        elif st[name][2] != rt[name][2]:
            same = sum(a == b for a, b in zip(st[name][2], rt[name][2]))
            out.append(f"tensor {name}: {len(st[name][2]) - same} of {len(st[name][2])} bytes "
                       "differ")
    for key in sorted(set(sm) | set(rm)):
        if key in UNREPRODUCIBLE or sm.get(key) == rm.get(key):
            continue
        out.append(f"metadata {key}: {describe(sm.get(key), rm.get(key))}")
    return out


def describe(shipped, retrained):
    """How two values of a metadata key differ; for JSON objects, by their differing keys."""
    def parsed(v):
        try:
            return json.loads(v) if v is not None else None
        except ValueError:
            return None
    a, b = parsed(shipped), parsed(retrained)
    if isinstance(a, dict) and isinstance(b, dict):
        parts = []
        for k in sorted(set(a) | set(b)):
            if a.get(k) != b.get(k):
                parts.append(f"{k}: " + describe(*(json.dumps(m[k]) if k in m else None
                                                   for m in (a, b))))
        return "; ".join(parts)
    shown = [repr(v) if v is not None else "(absent)" for v in (shipped, retrained)]
    shown = [s if len(s) <= 90 else s[:87] + "..." for s in shown]
    return f"{shown[0]} shipped, {shown[1]} retrained"


def run(command, cwd, log):
    with open(log, "w") as f:
        done = subprocess.run(command, cwd=cwd, stdout=f, stderr=subprocess.STDOUT)
    if done.returncode != 0:
        with open(log) as f:
            tail = f.read()[-2000:]
        raise RuntimeError(f"{' '.join(command)} exited with {done.returncode}:\n{tail}")


def check(path, args, work):
    """The differences of one file (empty: identical)."""
    shipped = read_safetensors(path)
    metadata = shipped[1]
    os.makedirs(work)
    # train records the dataset by its path relative to the working directory: the same path
    # here gives the same record.
    recorded = metadata.get("dataset", "dataset.tpds")
    if os.path.isabs(recorded) or ".." in recorded.split("/"):
        recorded = os.path.basename(recorded)
    dataset = os.path.join(work, recorded)
    os.makedirs(os.path.dirname(dataset), exist_ok=True)
    run(dataset_command(args.trajpred, metadata, args.data, dataset,
                        os.path.join(work, "dataset.json")), work,
        os.path.join(work, "dataset.log"))
    with open(os.path.join(work, "dataset.json")) as f:
        built = json.load(f)["sha256"]
    if built != metadata.get("dataset_sha256"):
        return [f"dataset_sha256: {metadata.get('dataset_sha256')!r} recorded, the rebuilt "
                f"dataset's is {built!r}"]
    out = os.path.join(work, "retrained.safetensors")
    command = train_command(args.trajpred, metadata, recorded, out)
    if "init_sha256" in metadata:
        command.append("--init=" + place_init(metadata, os.path.dirname(path), work))
    run(command, work, os.path.join(work, "train.log"))
    return differences(shipped, read_safetensors(out))


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("weights", nargs="*", help="weights files (default: models/*.safetensors)")
    parser.add_argument("--trajpred", default=os.path.join(root, "build/release/train/trajpred"))
    parser.add_argument("--data", default=os.path.join(root, "../shared/data/ngsim"),
                        help="directory holding the recorded dataset sources")
    parser.add_argument("--work", help="directory for the datasets, logs and retrained files "
                                       "(kept; default: a temporary one, removed)")
    parser.add_argument("--all_differences", action="store_true",
                        help="print every difference of a file, not only its first")
    parser.add_argument("--skip_code", type=int,
                        help="exit with this code when a recorded source is not under --data "
                             "(ctest's SKIP_RETURN_CODE)")
    args = parser.parse_args()
    args.trajpred = os.path.abspath(args.trajpred)
    args.data = os.path.abspath(args.data)
    files = args.weights or sorted(glob.glob(os.path.join(root, "models/*.safetensors")))
    if not files:
        print("check_shipped_weights: no weights files", file=sys.stderr)
        return 2
    work = args.work or tempfile.mkdtemp(prefix="check_shipped_weights.")
    status = 0
    try:
        print(f"ignored metadata: " + "; ".join(f"{k} ({v})" for k, v in UNREPRODUCIBLE.items()))
        for i, path in enumerate(files):
            name = os.path.basename(path)
            try:
                found = check(path, args, os.path.join(work, f"{i}_{name}"))
            except CannotCheck as e:
                if isinstance(e, MissingSource) and args.skip_code is not None:
                    print(f"{name}: skipped: {e}")
                    return args.skip_code
                print(f"{name}: cannot check: {e}")
                status = max(status, 2)
                continue
            except (RuntimeError, OSError, ValueError, KeyError) as e:
                print(f"{name}: failed: {e}")
                status = max(status, 2)
                continue
            commit = read_safetensors(path)[1].get("trainer_commit", "(not recorded)")
            if not found:
                print(f"{name}: identical (made at {commit[:12]})")
                continue
            status = max(status, 1)
            tensors = ("tensors identical, " if not any(d.startswith("tensor") for d in found)
                       else "")
            print(f"{name}: differs (made at {commit[:12]}; {tensors}{len(found)} difference(s)): "
                  f"{found[0]}")
            for line in found[1:] if args.all_differences else []:
                print(f"  {line}")
    finally:
        if not args.work:
            shutil.rmtree(work, ignore_errors=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
