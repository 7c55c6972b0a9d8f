#!/usr/bin/python3
"""The streaming clients' own CPU per frame at large frames (docs/BENCHMARKS.md, "The clients'
CPU per frame"): `trajpred-client replay` (C++) and trajpred_client.Client.stream (Python), each
in lockstep against one trajpred-server on 127.0.0.1, in both wire forms, on a synthetic
corridor of N vehicles (8 lanes 3.2 m wide, 20 m apart in each lane, 25 m/s, every vehicle
predicted once its 3 s history exists).

What is measured is the client process's CPU time, every thread (user + system), per frame:
- replay reads its input file before it streams, so each size and form is replayed twice, over
  --short and --long frames of the same file, and the difference of the two CPU times (from
  wait4's rusage) is divided by the difference of the frame counts: the cost of one more frame
  streamed, answered and tallied, the file's parsing cancelled out;
- the Python client runs in this process on frames built beforehand (numpy [N, 4] arrays):
  time.process_time() over the frames after the first --short (histories full), which includes
  gRPC's own threads in this process, and beside it the time spent in the client's own
  per-frame conversion alone (building the request, turning the answer into a FrameResult;
  time.thread_time() of the thread doing it).

The answer's latency is the server's and the machine's (shared, 2 cores), printed for context;
the repetitions of each size alternate the forms and the clients. Raw JSON lines go to --out.

  /usr/bin/python3 bench/client_cpu_bench.py [--build build/release] [--sizes 1000,5000,10000]
      [--short 35] [--long 65] [--repeat 2] [--model vanilla_lstm] [--wires packed,typed]
      [--out FILE]
"""
import argparse
import json
import os
import queue
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tests", "harness"))
from child_server import trajpred_server  # noqa: E402

LANES, LANE_WIDTH_M, GAP_M, SPEED_MPS, STEP_S = 8, 3.2, 20.0, 25.0, 0.1


def corridor(vehicles, frames):
    """[frames] arrays [vehicles, 4] (id, lane, x lateral, y along the road) in metres."""
    i = np.arange(vehicles)
    lane = 1 + i % LANES
    lateral = (lane - 0.5) * LANE_WIDTH_M
    start = GAP_M * (i // LANES) + 2.5 * lane
    out = []
    for f in range(frames):
        t = f * STEP_S
        sway = 0.2 * np.sin(0.7 * t + i)
        out.append(np.stack([i + 1, lane, lateral + sway, start + SPEED_MPS * t], axis=1)
                   .astype(np.float64))
    return out


def write_fcd(path, frames):
    """The corridor as SUMO FCD: x along the road, y = −lateral (median at y = 0)."""
    with open(path, "w") as f:
        f.write('<?xml version="1.0" encoding="UTF-8"?>\n<fcd-export>\n')
        for k, rows in enumerate(frames):
            f.write(f'<timestep time="{k * STEP_S:.2f}">\n')
            f.writelines(f'<vehicle id="v{int(v[0])}" x="{v[3]:.3f}" y="{-v[2]:.3f}"/>\n'
                         for v in rows)
            f.write("</timestep>\n")
        f.write("</fcd-export>\n")


def replay_cpu(client, target, fcd, frames, wire, model):
    """CPU seconds (user + system) of one lockstep replay of frames 0..frames-1, and its
    report's frame latency."""
    command = [client, "replay", f"--target={target}", f"--sumo_fcd={fcd}",
               f"--frames=0-{frames - 1}", "--rate=lockstep", f"--wire={wire}",
               f"--model={model}", "--progress=off"]
    p = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = p.stdout.read()
    _, status, usage = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        sys.exit(f"replay failed ({p.returncode}):\n{out}")
    return usage.ru_utime + usage.ru_stime, out


def python_cpu(tc, target, frames, warm, wire, model):
    """Python client, lockstep: (CPU s over frames warm.., their count, conversion CPU s,
    predicted vehicles per measured frame, p50 frame ms)."""
    from trajpred_client import client as impl
    ready = queue.Queue()
    marks = {}
    convert = [0.0]
    frame_pb = impl._frame_pb

    def timed_frame_pb(*args, **kwargs):
        t0 = time.thread_time()
        r = frame_pb(*args, **kwargs)
        convert[0] += time.thread_time() - t0 if "cpu" in marks else 0.0
        return r

    frame_result = impl._frame_result

    def timed_frame_result(r):
        t0 = time.thread_time()
        out = frame_result(r)
        convert[0] += time.thread_time() - t0 if "cpu" in marks else 0.0
        return out

    def requests():
        for k, rows in enumerate(frames):
            if k == warm:
                marks["cpu"] = time.process_time()
            marks.setdefault("sent", {})[k] = time.perf_counter()
            yield (k, k * 100_000, rows)
            ready.get(timeout=120)

    impl._frame_pb, impl._frame_result = timed_frame_pb, timed_frame_result
    latencies, predicted = [], 0
    try:
        with tc.Client(target, wire=wire, model=model, timeout=None) as c:
            for r in c.stream(requests()):
                if r.frame_id >= warm:
                    latencies.append(1e3 * (time.perf_counter() - marks["sent"][r.frame_id]))
                    predicted += len(r.predictions)
                if r.frame_id == len(frames) - 1:
                    cpu = time.process_time() - marks["cpu"]
                ready.put(None)
    finally:
        impl._frame_pb, impl._frame_result = frame_pb, frame_result
    n = len(frames) - warm
    return cpu, n, convert[0], predicted / n, float(np.median(latencies))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=os.path.join(ROOT, "build", "release"))
    ap.add_argument("--sizes", default="1000,5000,10000")
    ap.add_argument("--short", type=int, default=35, help="frames of the short replay (> 31)")
    ap.add_argument("--long", type=int, default=65)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--model", default="vanilla_lstm")
    ap.add_argument("--wires", default="packed,typed", help="the wire forms measured")
    ap.add_argument("--out", default="/tmp/client_cpu_bench.jsonl")
    args = ap.parse_args()
    sys.path.insert(0, os.path.join(args.build, "python"))
    import trajpred_client as tc
    sizes = [int(s) for s in args.sizes.split(",")]
    work = tempfile.mkdtemp(prefix="trajpred_client_cpu_")
    client = os.path.join(args.build, "client", "trajpred-client")
    server = trajpred_server(os.path.join(args.build, "server", "trajpred-server"), work,
                             f"--stream_max_vehicles={max(sizes)}", cwd=ROOT)
    try:
        with open(args.out, "a") as out:
            print(f"{time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime())} UTC, load average "
                  f"{os.getloadavg()[0]:.2f}, model {args.model}")
            print("| vehicles | client | wire | CPU ms/frame | conversion ms/frame | "
                  "predicted/frame | p50 frame ms | load |")
            print("|---:|---|---|---:|---:|---:|---:|---:|")
            for n in sizes:
                frames = corridor(n, args.long)
                fcd = os.path.join(work, f"corridor{n}.xml")
                write_fcd(fcd, frames)
                for rep in range(args.repeat):
                    wires = args.wires.split(",")
                    wires = wires if rep % 2 == 0 else wires[::-1]
                    for wire in wires:
                        short, _ = replay_cpu(client, server.target, fcd, args.short, wire,
                                              args.model)
                        long, report = replay_cpu(client, server.target, fcd, args.long, wire,
                                                  args.model)
                        per = 1e3 * (long - short) / (args.long - args.short)
                        row = {"vehicles": n, "client": "replay", "wire": wire,
                               "cpu_ms_per_frame": per, "load": os.getloadavg()[0],
                               "report_tail": report.strip().splitlines()[-12:]}
                        out.write(json.dumps(row) + "\n")
                        print(f"| {n} | replay (C++) | {wire} | {per:.2f} | | | | "
                              f"{row['load']:.1f} |", flush=True)
                        cpu, count, conv, predicted, p50 = python_cpu(
                            tc, server.target, frames, args.short, wire, args.model)
                        row = {"vehicles": n, "client": "python", "wire": wire,
                               "cpu_ms_per_frame": 1e3 * cpu / count,
                               "conversion_ms_per_frame": 1e3 * conv / count,
                               "predicted_per_frame": predicted, "p50_ms": p50,
                               "load": os.getloadavg()[0]}
                        out.write(json.dumps(row) + "\n")
                        print(f"| {n} | Python | {wire} | {row['cpu_ms_per_frame']:.2f} | "
                              f"{row['conversion_ms_per_frame']:.2f} | {predicted:.0f} | "
                              f"{p50:.1f} | {row['load']:.1f} |", flush=True)
    finally:
        server.stop()


if __name__ == "__main__":
    main()
