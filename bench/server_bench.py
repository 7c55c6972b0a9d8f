#!/usr/bin/python3
"""The server benchmark of docs/BENCHMARKS.md (## Server), everything in one run on this machine:
trajpred-server and bench/python_server.py (PyTorch reference) on loopback, driven by
trajpred-load, plus trajpred-load --inprocess (the model alone, same scenes and conversion) as the
anchor for the server's overhead. Prints a Markdown table and writes the raw JSON lines.

  /usr/bin/python3 bench/server_bench.py [--build build/release] [--duration 5]
      [--weights models/cnn_lstm_us101.safetensors] [--out /tmp/server_bench.jsonl]
Without the weights file, PyTorch-default weights are written (the speed does not depend on
the values).
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tests", "harness"))
from child_server import ChildServer, trajpred_server  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=os.path.join(ROOT, "build", "release"))
    ap.add_argument("--duration", type=float, default=5)
    ap.add_argument("--weights", default=os.path.join(ROOT, "models", "cnn_lstm_us101.safetensors"))
    ap.add_argument("--out", default="/tmp/server_bench.jsonl")
    ap.add_argument("--skip_python", action="store_true")
    args = ap.parse_args()
    work = tempfile.mkdtemp(prefix="trajpred_bench_")
    weights = os.path.join(work, "model.safetensors")
    alt = os.path.join(work, "alt.safetensors")
    if os.path.exists(args.weights):
        shutil.copy(args.weights, weights)
    else:
        print(f"note: {args.weights} absent; PyTorch-default weights", file=sys.stderr)
        subprocess.run([sys.executable, os.path.join(ROOT, "bench", "make_test_weights.py"), weights],
                       check=True)
    subprocess.run([sys.executable, os.path.join(ROOT, "bench", "make_test_weights.py"), alt,
                    "--seed", "2"], check=True)
    load = os.path.join(args.build, "client", "trajpred-load")
    server_bin = os.path.join(args.build, "server", "trajpred-server")
    served = os.path.join(work, "served.safetensors")
    shutil.copy(weights, served)

    servers = [trajpred_server(server_bin, work, "--model", f"m={served}", "--metrics_address=",
                               "--reload_interval", "200ms")]
    cpp = servers[-1].target
    # Two variants for the defaults' measurements: no inline compute, and a batching delay.
    variants = {}
    for name, flags in (("noinline", ["--inline_when_idle=false"]),
                        ("delay200", ["--max_delay", "200us"])):
        servers.append(trajpred_server(server_bin, work, "--model", f"m={weights}",
                                       "--metrics_address=", *flags, name=f"server_{name}"))
        variants[name] = servers[-1].target
    py = None
    if not args.skip_python:
        servers.append(ChildServer([sys.executable, os.path.join(ROOT, "bench", "python_server.py"),
                                    "--weights", weights, "--address", "127.0.0.1:0"], work,
                                   name="python"))
        py = servers[-1].target

    rows = []
    out = open(args.out, "w")

    def run(label, *flags):
        cmd = [load, "--json", f"--duration={args.duration}s", "--warmup=1s", *flags]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0 and not r.stdout:
            print(f"{label}: failed: {r.stderr}", file=sys.stderr)
            return None
        j = json.loads(r.stdout)
        j["label"] = label
        out.write(json.dumps(j) + "\n")
        out.flush()
        rows.append(j)
        print(f"{label}: {j['scenes_per_s']:.0f} scenes/s, p50 {j['latency_us']['p50']:.0f} µs, "
              f"p99 {j['latency_us']['p99']:.0f} µs, errors {j['errors']}", file=sys.stderr)
        return j

    run("in-process Predict c=1", "--inprocess", weights, "--concurrency", "1")
    run("in-process batch(256) c=2", "--inprocess", weights, "--mode", "batch", "--batch", "256",
        "--concurrency", "2")
    run("trajpred-server Predict c=1", "--target", cpp, "--concurrency", "1")
    run("trajpred-server --inline_when_idle false, Predict c=1", "--target", variants["noinline"],
        "--concurrency", "1")
    run("trajpred-server Predict c=32", "--target", cpp, "--concurrency", "32")
    run("trajpred-server --inline_when_idle false, Predict c=32", "--target", variants["noinline"],
        "--concurrency", "32")
    run("trajpred-server --max_delay 200us, Predict c=32", "--target", variants["delay200"],
        "--concurrency", "32")
    run("trajpred-server BatchPredict(256) c=2", "--target", cpp, "--mode", "batch", "--batch", "256",
        "--concurrency", "2")
    run("trajpred-server BatchPredict(256) c=4", "--target", cpp, "--mode", "batch", "--batch", "256",
        "--concurrency", "4")

    # A reload every second: alternate two weights files by atomic rename during the load.
    stop = threading.Event()
    swaps = [0]

    def reloader():
        files = [alt, weights]
        while not stop.wait(1.0):
            tmp = served + ".tmp"
            shutil.copy(files[swaps[0] % 2], tmp)
            os.rename(tmp, served)
            swaps[0] += 1

    t = threading.Thread(target=reloader)
    t.start()
    j = run("trajpred-server Predict c=32, reload every 1 s", "--target", cpp, "--concurrency", "32")
    stop.set()
    t.join()
    if j:
        j["reloads"] = swaps[0]
    run("trajpred-server Predict c=32 (again, no reload)", "--target", cpp, "--concurrency", "32")

    if py:
        run("python+PyTorch Predict c=1", "--target", py, "--concurrency", "1")
        run("python+PyTorch Predict c=32", "--target", py, "--concurrency", "32")
        run("python+PyTorch BatchPredict(256) c=2", "--target", py, "--mode", "batch", "--batch",
            "256", "--concurrency", "2")

    for s in servers:
        s.stop()
    print("| run | scenes/s | calls/s | p50 µs | p90 µs | p99 µs | p99.9 µs | errors |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for r in rows:
        lat = r["latency_us"]
        errors = ", ".join(f"{k} {v}" for k, v in r["errors"].items()) or "0"
        extra = f" ({r['reloads']} reloads)" if "reloads" in r else ""
        print(f"| {r['label']}{extra} | {r['scenes_per_s']:.0f} | {r['calls_per_s']:.0f} | "
              f"{lat['p50']:.0f} | {lat['p90']:.0f} | {lat['p99']:.0f} | {lat['p99.9']:.0f} | {errors} |")
    print(f"\nraw: {args.out}; logs: {work}", file=sys.stderr)


if __name__ == "__main__":
    main()
