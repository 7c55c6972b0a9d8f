#!/usr/bin/python3
"""The wire-form and call-path benchmark of docs/BENCHMARKS.md (## Wire forms and the call path),
everything in one run: trajpred-server and bench/floor_server (a bare gRPC server answering a
fixed trajectory) each on TCP loopback and on a Unix domain socket, driven by trajpred-load,
beside trajpred-load --inprocess (the model and conversion alone) as the anchor, and a third
floor_server that keeps each Predict busy --busy_us microseconds (a server whose only work is a
model of that duration). Prints a Markdown table per run, then the TCP trajpred-server's own
per-Predict times from its metrics (the forward pass, and the whole handler); the raw JSON lines
go to --out.

  /usr/bin/python3 bench/wire_server_bench.py [--build build/release] [--duration 5] [--runs 2]
      [--weights models/cnn_lstm_us101.safetensors] [--busy_us 25]
      [--out /tmp/wire_server_bench.jsonl]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import urllib.request

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tests", "harness"))
from child_server import trajpred_server  # noqa: E402


def wait_for(predicate, proc, what):
    for _ in range(600):
        if predicate():
            return
        if proc.poll() is not None:
            sys.exit(f"{what} exited at start")
        time.sleep(0.05)
    sys.exit(f"{what} did not start")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=os.path.join(ROOT, "build", "release"))
    ap.add_argument("--duration", type=float, default=5)
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--weights", default=os.path.join(ROOT, "models", "cnn_lstm_us101.safetensors"))
    ap.add_argument("--busy_us", type=int, default=25)
    ap.add_argument("--out", default="/tmp/wire_server_bench.jsonl")
    args = ap.parse_args()
    work = tempfile.mkdtemp(prefix="trajpred_wire_")
    load = os.path.join(args.build, "client", "trajpred-load")
    server_bin = os.path.join(args.build, "server", "trajpred-server")
    floor_bin = os.path.join(args.build, "bench", "floor_server")

    servers, procs = [], []
    try:
        servers.append(trajpred_server(server_bin, work, "--model", f"m={args.weights}"))
        tcp, metrics_port = servers[-1].target, servers[-1].metrics_port
        uds = f"unix:{work}/trajpred.sock"
        servers.append(trajpred_server(server_bin, work, "--model", f"m={args.weights}",
                                       "--address", uds, "--metrics_address=", name="server_uds"))
        floor_tcp = "127.0.0.1:50871"
        floor_uds = f"unix:{work}/floor.sock"
        floor_busy = "127.0.0.1:50872"
        for command in ([floor_tcp], [floor_uds], [floor_busy, str(args.busy_us)]):
            address = command[0]
            procs.append(subprocess.Popen([floor_bin] + command, stdout=subprocess.PIPE,
                                          stderr=subprocess.STDOUT))
            proc = procs[-1]
            wait_for(lambda: proc.stdout.readline(), proc, "floor_server " + address)

        common = ["--json", "--warmup=1s", f"--duration={args.duration}s"]
        cases = []
        for wire in ("packed", "typed"):
            cases.append((f"BatchPredict(256) c=2 in-process, {wire}",
                          ["--inprocess", args.weights, "--mode=batch", "--batch=256",
                           "--concurrency=2", f"--wire={wire}"]))
            cases.append((f"BatchPredict(256) c=2 trajpred-server TCP, {wire}",
                          ["--target", tcp, "--mode=batch", "--batch=256", "--concurrency=2",
                           f"--wire={wire}"]))
        for name, target in (("TCP", tcp), ("unix", uds)):
            cases.append((f"Predict c=1 floor_server {name}",
                          ["--target", floor_tcp if name == "TCP" else floor_uds,
                           "--concurrency=1"]))
            if name == "TCP":
                cases.append((f"Predict c=1 floor_server TCP, {args.busy_us} µs busy per call",
                              ["--target", floor_busy, "--concurrency=1"]))
            for wire in ("typed", "packed"):
                cases.append((f"Predict c=1 trajpred-server {name}, {wire}",
                              ["--target", target, "--concurrency=1", f"--wire={wire}"]))
        with open(args.out, "a") as out:
            for run in range(1, args.runs + 1):
                print(f"\nrun {run}: {time.strftime('%H:%M:%S', time.gmtime())} UTC, "
                      f"load average {os.getloadavg()[0]:.2f}")
                print("| what | scenes/s | calls/s | p50 µs | p90 µs | p99 µs |")
                print("|---|---:|---:|---:|---:|---:|")
                for what, flags in cases:
                    r = subprocess.run([load] + common + flags, capture_output=True, text=True)
                    if r.returncode != 0:
                        sys.exit(f"{what}: trajpred-load failed:\n{r.stdout}{r.stderr}")
                    j = json.loads(r.stdout.strip().splitlines()[-1])
                    j["what"], j["run"] = what, run
                    out.write(json.dumps(j) + "\n")
                    lat = j["latency_us"]
                    print(f"| {what} | {j['scenes_per_s']:.0f} | {j['calls_per_s']:.1f} | "
                          f"{lat['p50']:.0f} | {lat['p90']:.0f} | {lat['p99']:.0f} |", flush=True)
                compute, handler = predict_stage_means(metrics_port)
                print(f"\ntrajpred-server TCP, its own means per Predict so far: forward pass "
                      f"{compute:.1f} µs, whole handler {handler:.1f} µs", flush=True)
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait()
        for s in servers:
            s.stop()


def predict_stage_means(metrics_port):
    """Mean µs per Predict of the stages `compute` and `total` from the server's histograms."""
    text = urllib.request.urlopen(f"http://127.0.0.1:{metrics_port}/metrics", timeout=10).read()
    sums = {}
    for line in text.decode().splitlines():
        for stage in ("compute", "total"):
            for kind in ("sum", "count"):
                key = (f'trajpred_request_latency_seconds_{kind}{{method="Predict",'
                       f'stage="{stage}"}}')
                if line.startswith(key + " "):
                    sums[(stage, kind)] = float(line.split()[-1])
    mean = [1e6 * sums[(stage, "sum")] / max(sums[(stage, "count")], 1)
            for stage in ("compute", "total")]
    return mean[0], mean[1]


if __name__ == "__main__":
    main()
