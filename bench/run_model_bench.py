#!/usr/bin/python3
"""Runs model_bench and PyTorch 1.13 on the same weights and scenes, in one run, side by side.

  /usr/bin/python3 bench/run_model_bench.py [--bench build/release/bench/model_bench]
                                            [--min-time 0.5] [--arch cnn_lstm ...]

trajpred runs its served path (the packed kernels of the instruction set this CPU selects;
TRAJPRED_ISA overrides) and, as a column beside it, the Eigen layer code they replaced.
Weights are PyTorch-default random (tests/reference/make_parity_case.py, "default" variant),
1,024 plausible scenes; batches take consecutive scenes. Both sides run on one thread:
  single scene  median wall-clock time of one call (trajpred: p50 of the calls in model_bench);
  batch B       thread CPU time per call, and scenes/s from it (Google Benchmark's default).
PyTorch also runs the largest batches on 2 threads (wall clock), the anchor the figures are quoted against.
Prints a Markdown table for docs/BENCHMARKS.md. With the defaults it runs for minutes: a progress
line on stderr starts each step (model_bench per architecture, then PyTorch per architecture) with
the time so far.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests", "reference"))

import torch  # noqa: E402

import make_parity_case  # noqa: E402
import trajpred_ref as ref  # noqa: E402

BATCHES = [1, 8, 64, 256, 1024]
POOL = 1024


class Progress:
    """One stderr line per step, "run_model_bench: [3/10 after 0:42] PyTorch, cnn_lstm"."""

    def __init__(self, steps):
        self.steps, self.done, self.start = steps, 0, time.monotonic()

    def elapsed(self):
        seconds = int(time.monotonic() - self.start)
        return f"{seconds // 60}:{seconds % 60:02d}"

    def step(self, what):
        self.done += 1
        print(f"run_model_bench: [{self.done}/{self.steps} after {self.elapsed()}] {what}",
              file=sys.stderr, flush=True)

    def finish(self):
        print(f"run_model_bench: done after {self.elapsed()}", file=sys.stderr, flush=True)


def run_cpp(bench, inputs, min_time, archs, progress):
    """trajpred's figures by (path, arch, single or batch) and the instruction set it serves with.

    Paths: "served" (the packed kernels of the set this CPU selects) and "layer" (the Eigen
    layer code they replaced, the anchor inside trajpred). One model_bench run per
    architecture, so that the progress lines come between them."""
    benchmarks = []
    for arch in archs:
        progress.step(f"model_bench, {arch}")
        out = json.loads(subprocess.run(
            [bench, f"--trajpred_inputs={inputs}", f"--benchmark_min_time={min_time}",
             f"--benchmark_filter=^(single|batch)/{arch}/", "--benchmark_format=json",
             "--trajpred_kernels=selected,layer"],
            check=True, stdout=subprocess.PIPE).stdout)
        benchmarks += out["benchmarks"]
    isa = out["context"]["trajpred_isa"]
    results = {}
    for b in benchmarks:
        kind, arch, path, *rest = b["name"].split("/")
        path = "layer" if path == "layer" else "served"
        scale = {"ns": 1e-3, "us": 1.0, "ms": 1e3}[b["time_unit"]]
        if kind == "single":
            value = b["p50_us"]
            key = "single"
        else:
            value = b["cpu_time"] * scale
            key = int(rest[0])
        results[(path, arch, key)] = value
        if path == "served":  # constant_velocity has the one path ("any") for both columns
            results.setdefault(("layer", arch, key), value)
    return results, isa


def torch_model(arch, inputs):
    if arch == "constant_velocity":
        return ref.constant_velocity
    tensors, _ = ref.load_safetensors(os.path.join(inputs, f"{arch}.default.safetensors"))
    model = ref.TrajPred(arch).eval()
    model.load_state_dict(tensors, strict=True)
    return model


def time_calls(fn, min_time, clock):
    """Per-call times (µs) of fn() until min_time seconds of calls (at least 5) have run."""
    for _ in range(3):
        fn()
    times = []
    total = 0.0
    while total < min_time or len(times) < 5:
        start = clock()
        fn()
        t = clock() - start
        times.append(t * 1e6)
        total += t
    return times


def run_torch(inputs, min_time, archs, progress):
    results = {}
    with torch.inference_mode():
        for arch in archs:
            progress.step(f"PyTorch, {arch}")
            model = torch_model(arch, inputs)
            raw = bytearray(open(os.path.join(inputs, f"{arch}.scenes.f32"), "rb").read())
            scenes = torch.frombuffer(raw, dtype=torch.float32).reshape(POOL, 9, 16, 2)
            torch.set_num_threads(1)
            singles = iter(range(10 ** 9))
            results[(arch, "single")] = statistics.median(time_calls(
                lambda: model(scenes[[next(singles) % POOL]]), min_time, time.perf_counter))
            for batch in BATCHES:
                x = scenes[:batch].contiguous()
                results[(arch, batch)] = statistics.mean(
                    time_calls(lambda: model(x), min_time, time.thread_time))
            torch.set_num_threads(2)
            for batch in (256, 1024):
                x = scenes[:batch].contiguous()
                results[(arch, batch, 2)] = statistics.median(
                    time_calls(lambda: model(x), min_time, time.perf_counter))
    return results


def fmt_us(us):
    return f"{us:,.3f}" if us < 10 else f"{us:,.1f}"


def fmt_rate(us_per_call, batch):
    return f"{batch / us_per_call * 1e6:,.0f}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bench", default=os.path.join(HERE, "..", "build", "release", "bench",
                                                        "model_bench"))
    parser.add_argument("--min-time", type=float, default=0.5)
    parser.add_argument("--arch", nargs="*", default=["cnn_lstm", "fc_lstm", "interaction_only",
                                                      "vanilla_lstm", "constant_velocity"])
    args = parser.parse_args()
    if not os.path.exists(args.bench):
        sys.exit(f"run_model_bench: {args.bench} is not built; build it with "
                 "`cmake --build --preset release --target model_bench`")
    with tempfile.TemporaryDirectory() as inputs:
        for k, arch in enumerate(args.arch):
            make_parity_case.torch_model(arch, POOL, 20201001 + 1000 * k, inputs)
        load_before = os.getloadavg()
        progress = Progress(2 * len(args.arch))
        cpp, isa = run_cpp(args.bench, inputs, args.min_time, args.arch, progress)
        py = run_torch(inputs, args.min_time, args.arch, progress)
        load_after = os.getloadavg()
        progress.finish()

    print(f"PyTorch {torch.__version__}, {os.cpu_count()} CPUs, load average "
          f"{load_before[0]:.2f} before / {load_after[0]:.2f} after, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; trajpred's packed kernels "
          f"for {isa}, beside its Eigen layer code\n")
    print("| architecture | call | trajpred µs/call | trajpred scenes/s | layer code µs/call "
          "| PyTorch µs/call | PyTorch scenes/s | speed-up over PyTorch |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for arch in args.arch:
        for key in ["single"] + BATCHES:
            c, e, p = cpp[("served", arch, key)], cpp[("layer", arch, key)], py[(arch, key)]
            batch = 1 if key == "single" else key
            label = "single (median)" if key == "single" else f"batch {key}"
            print(f"| {arch} | {label} | {fmt_us(c)} | {fmt_rate(c, batch)} | {fmt_us(e)} | "
                  f"{fmt_us(p)} | {fmt_rate(p, batch)} | {p / c:,.1f}× |")
        for batch in (256, 1024):
            p = py[(arch, batch, 2)]
            c, e = cpp[("served", arch, batch)], cpp[("layer", arch, batch)]
            print(f"| {arch} | batch {batch}, PyTorch on 2 threads | {fmt_us(c)} | "
                  f"{fmt_rate(c, batch)} | {fmt_us(e)} | {fmt_us(p)} | {fmt_rate(p, batch)} | "
                  f"{p / c:,.1f}× |")


if __name__ == "__main__":
    main()
