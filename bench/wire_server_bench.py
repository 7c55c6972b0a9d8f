#!/usr/bin/python3
"""The wire-form and call-path benchmark of docs/BENCHMARKS.md (## Wire forms and the call path),
everything in one run: trajpred-server and bench/floor_server (a bare gRPC server answering a
fixed trajectory) each on TCP loopback and on a Unix domain socket, driven by trajpred-load,
beside trajpred-load --inprocess (the model and conversion alone) as the anchor, and a third
floor_server that keeps each Predict busy --busy_us microseconds (a server whose only work is a
model of that duration). Each run measures every case once, the BatchPredict cases in the
opposite order from the run before (the machine's speed drifts within minutes), and prints a
Markdown table: throughput; served BatchPredict against the fastest in-process path of that run;
CPU per scene of trajpred-load itself (the client, which shares the cores), of the TCP
trajpred-server process (/proc/PID/stat, user + system, over the case; every scene it forwarded,
from its metrics) and of the forward pass inside it (its `compute` stage, wall). Then the TCP
server's own per-Predict means from its metrics. The raw JSON lines go to --out.

  /usr/bin/python3 bench/wire_server_bench.py [--build build/release] [--duration 5] [--runs 3]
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
    ap.add_argument("--runs", type=int, default=3)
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
        batch_cases, call_cases = [], []
        for wire in ("packed", "typed"):
            batch_cases.append((f"BatchPredict(256) c=2 in-process, {wire}",
                                ["--inprocess", args.weights, "--mode=batch", "--batch=256",
                                 "--concurrency=2", f"--wire={wire}"]))
            batch_cases.append((f"BatchPredict(256) c=2 trajpred-server TCP, {wire}",
                                ["--target", tcp, "--mode=batch", "--batch=256",
                                 "--concurrency=2", f"--wire={wire}"]))
        for name, target in (("TCP", tcp), ("unix", uds)):
            call_cases.append((f"Predict c=1 floor_server {name}",
                               ["--target", floor_tcp if name == "TCP" else floor_uds,
                                "--concurrency=1"]))
            if name == "TCP":
                busy = f"Predict c=1 floor_server TCP, {args.busy_us} µs busy per call"
                call_cases.append((busy, ["--target", floor_busy, "--concurrency=1"]))
            for wire in ("typed", "packed"):
                call_cases.append((f"Predict c=1 trajpred-server {name}, {wire}",
                                   ["--target", target, "--concurrency=1", f"--wire={wire}"]))
        tcp_server = servers[0]
        with open(args.out, "a") as out:
            for run in range(1, args.runs + 1):
                print(f"\nrun {run}: {time.strftime('%H:%M:%S', time.gmtime())} UTC, "
                      f"load average {os.getloadavg()[0]:.2f}")
                print("| what | scenes/s | of the fastest in-process | calls/s | p50 µs | p99 µs "
                      "| client CPU µs/scene | server CPU µs/scene | forward pass µs/scene |")
                print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
                ordered = batch_cases if run % 2 else batch_cases[::-1]
                results = {}
                for what, flags in ordered + call_cases:
                    if what == call_cases[0][0]:
                        # The BatchPredict rows once the run's fastest in-process path is known.
                        for batch_what, _ in batch_cases:
                            print(row(batch_what, results[batch_what], results), flush=True)
                    served = tcp in flags
                    before = server_usage(tcp_server) if served else None
                    r = subprocess.run([load] + common + flags, capture_output=True, text=True)
                    if r.returncode != 0:
                        sys.exit(f"{what}: trajpred-load failed:\n{r.stdout}{r.stderr}")
                    j = json.loads(r.stdout.strip().splitlines()[-1])
                    if served:
                        after = server_usage(tcp_server)
                        scenes = after["scenes"] - before["scenes"]
                        j["server_cpu_us_per_scene"] = (
                            1e6 * (after["cpu_s"] - before["cpu_s"]) / max(scenes, 1))
                        j["server_forward_us_per_scene"] = (
                            1e6 * (after["compute_s"] - before["compute_s"]) / max(scenes, 1))
                    j["what"], j["run"] = what, run
                    j["load_average"] = os.getloadavg()[0]
                    out.write(json.dumps(j) + "\n")
                    results[what] = j
                    if j["mode"] != "batch":
                        print(row(what, j, results), flush=True)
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


def fastest_inprocess(results):
    """The higher in-process BatchPredict throughput of this run (either wire form)."""
    return max((j["scenes_per_s"] for what, j in results.items() if "in-process" in what),
               default=0)


def row(what, j, results):
    lat = j["latency_us"]
    share = ""
    if "trajpred-server" in what and j["mode"] == "batch" and fastest_inprocess(results) > 0:
        share = f"{100 * j['scenes_per_s'] / fastest_inprocess(results):.0f} %"
    server = (f"{j['server_cpu_us_per_scene']:.1f}" if "server_cpu_us_per_scene" in j else "")
    forward = (f"{j['server_forward_us_per_scene']:.1f}"
               if "server_forward_us_per_scene" in j and j["mode"] == "batch" else "")
    return (f"| {what} | {j['scenes_per_s']:.0f} | {share} | {j['calls_per_s']:.1f} | "
            f"{lat['p50']:.0f} | {lat['p99']:.0f} | {j['client_cpu_us_per_scene']:.1f} | "
            f"{server} | {forward} |")


def server_usage(server):
    """The server process's CPU seconds (user + system, every thread) from /proc/PID/stat, the
    scenes it has forwarded and the seconds its forward passes of BatchPredict took (metrics)."""
    with open(f"/proc/{server.pid}/stat") as f:
        # The fields after the command name (which may hold spaces) in parentheses; utime and
        # stime are fields 14 and 15 of the whole line, in clock ticks.
        fields = f.read().rsplit(")", 1)[1].split()
    cpu_s = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    m = server.metrics()
    return {"cpu_s": cpu_s, "scenes": m.get("trajpred_batch_scenes_sum", 0.0),
            "compute_s": m.get('trajpred_request_latency_seconds_sum{method="BatchPredict",'
                               'stage="compute"}', 0.0)}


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
