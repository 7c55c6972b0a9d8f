#!/usr/bin/python3
"""Replays SUMO corridors of growing size into a real trajpred-server and writes one CSV row per
replay: the scale table of docs/BENCHMARKS.md, "Simulated corridors (SUMO)".

    bench/sumo/scale_run.py --bin build/release --models_dir . \
        --fcd 500=a.xml,1000=b.xml --frames_1x 0-599 --frames_lockstep 500=0-599,1000=0-399 \
        --csv scale.csv

For each FCD file a fresh server is started (127.0.0.1, free ports from --port_file, the
default models, --stream_max_vehicles raised above the file's frames), so that its idle RSS is
the baseline the tracked vehicles are measured against. Then, one after the other (never two
at once: the machine is shared and small), `trajpred-client replay --sumo_fcd` at --rate=1x (a
live 10 Hz feed: does the server keep up, how many frames does it skip) and at
--rate=lockstep for each --lockstep_model (every frame predicted: the sustained rate and the
latency of one frame). While a replay runs, the server's VmRSS is read from /proc/PID/status
every 0.2 s; the row keeps the idle value, the peak, and the peak minus idle divided by the
vehicles per frame (memory per tracked vehicle: the stream's tracks, the frame's scenes and
gRPC's buffers for the frame, which all grow with the vehicles). The load average (uptime)
before and after each replay goes into the row: on a shared machine every figure needs it.
"""

import argparse
import csv
import os
import re
import subprocess
import sys
import tempfile
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tests", "harness"))
from child_server import trajpred_server  # noqa: E402


def rss_kib(pid):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def load_average():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


class Sampler:
    """Polls a process's VmRSS in the background and keeps the peak."""

    def __init__(self, pid, period_s=0.2):
        self.pid, self.period_s, self.peak = pid, period_s, 0
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.is_set():
            try:
                self.peak = max(self.peak, rss_kib(self.pid))
            except OSError:
                return
            self._stop.wait(self.period_s)

    def __enter__(self):
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join()


def start_server(a, work_dir, *flags, name="server"):
    """A fresh trajpred-server of the build --bin on free ports of 127.0.0.1 with `flags`. The
    default --model paths are relative: the server runs in --models_dir, the checkout holding
    models/."""
    return trajpred_server(os.path.join(a.bin, "server/trajpred-server"), work_dir, *flags,
                           name=name, cwd=a.models_dir)


def parse_replay(out):
    def num(pattern, group=1, cast=float):
        m = re.search(pattern, out)
        return cast(m.group(group)) if m else None

    return {
        "elapsed_s": num(r"elapsed ([\d.]+) s"),
        "frames_s_sent": num(r"([\d.]+) frames/s sent"),
        "frames_s_predicted": num(r"([\d.]+) frames/s predicted"),
        "results": num(r"results (\d+)", cast=int),
        "skipped": num(r"skipped by the server (\d+)", cast=int),
        "frame_errors": num(r"frame errors (\d+)", cast=int),
        "model": num(r"model (\S+ \S+ \S+): \d+ frames", cast=str),
        "predicted_per_frame": num(r"vehicles per predicted frame: model ([\d.]+)"),
        "predicted_max": num(r"vehicles per predicted frame: model [\d.]+ \(min \d+, max (\d+)\)"),
        "incomplete_per_frame": num(r"incomplete ([\d.]+)"),
        "p50_ms": num(r"latency \(send -> result\) ms: p50 ([\d.]+)"),
        "p90_ms": num(r"p90 ([\d.]+) p99"),
        "p99_ms": num(r"p99 ([\d.]+) max"),
        "max_ms": num(r"p99 [\d.]+ max ([\d.]+)"),
    }


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--bin", required=True, help="the release build directory")
    p.add_argument("--models_dir", required=True, help="the checkout whose models/ are served")
    p.add_argument("--fcd", required=True, help="LABEL=FILE,... in the order to run")
    p.add_argument("--vehicles", default="", help="LABEL=MEAN:MAX,...: vehicles per frame of "
                   "the file (fcd_tools.py stats): MEAN divides the RSS growth, MAX sets "
                   "--stream_max_vehicles (default 100000)")
    p.add_argument("--frames_1x", default="0-599")
    p.add_argument("--frames_lockstep", default="", help="LABEL=A-B,...; default --frames_1x")
    p.add_argument("--lockstep_model", action="append", default=[],
                   help="model for the lockstep replays (repeatable; default: the server's default)")
    p.add_argument("--rate_1x", default="1x", help="the first replay's --rate: 1x, or e.g. max "
                   "to see the server's backpressure")
    p.add_argument("--model_1x", default="", help="model for the 1x replay (default: the "
                   "server's default)")
    p.add_argument("--no_lockstep", action="store_true", help="only the 1x replay")
    p.add_argument("--server_flag", action="append", default=[])
    p.add_argument("--csv", required=True)
    p.add_argument("--log_dir", default=None, help="keep each replay's output here")
    a = p.parse_args()

    fcds = [kv.split("=", 1) for kv in a.fcd.split(",")]
    lock_frames = dict(kv.split("=", 1) for kv in a.frames_lockstep.split(",") if kv)
    vehicles = {k: tuple(float(x) for x in v.split(":"))
                for k, v in (kv.split("=", 1) for kv in a.vehicles.split(",") if kv)}
    models = a.lockstep_model or [""]
    tmp = tempfile.mkdtemp(prefix="scale_run.")
    log_dir = a.log_dir or tmp
    os.makedirs(log_dir, exist_ok=True)
    fields = ["label", "fcd", "rate", "model_flag", "frames", "load_before", "load_after",
              "rss_idle_mib", "rss_peak_mib", "rss_per_vehicle_kib"] + list(parse_replay("").keys())
    with open(a.csv, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for label, path in fcds:
            max_vehicles = int(vehicles.get(label, (0, 100000))[1])
            server = start_server(a, tmp, "--stream_max_vehicles=%d" % max_vehicles,
                                  *a.server_flag, name="server_" + label)
            time.sleep(2)  # the models loaded and the first reload check done: idle
            idle = rss_kib(server.pid)
            runs = [(a.rate_1x, a.model_1x, a.frames_1x)] + ([] if a.no_lockstep else [
                ("lockstep", m, lock_frames.get(label, a.frames_1x)) for m in models])
            for rate, model, frames in runs:
                cmd = [os.path.join(a.bin, "client/trajpred-client"), "replay",
                       "--sumo_fcd=" + path, "--target=" + server.target, "--rate=" + rate,
                       "--frames=" + frames, "--progress=off"]
                if model:
                    cmd.append("--model=" + model)
                before = load_average()
                with Sampler(server.pid) as s:
                    r = subprocess.run(cmd, capture_output=True, text=True)
                after = load_average()
                name = "%s_%s%s.txt" % (label, rate, "_" + model if model else "")
                with open(os.path.join(log_dir, name), "w") as lf:
                    lf.write(" ".join(cmd) + "\n" + r.stdout + r.stderr)
                if r.returncode != 0:
                    print("replay failed (%d): %s" % (r.returncode, r.stderr.strip()),
                          file=sys.stderr)
                row = {"label": label, "fcd": path, "rate": rate, "model_flag": model,
                       "frames": frames, "load_before": before, "load_after": after,
                       "rss_idle_mib": round(idle / 1024, 1),
                       "rss_peak_mib": round(s.peak / 1024, 1)}
                row.update(parse_replay(r.stdout))
                if label in vehicles:
                    row["rss_per_vehicle_kib"] = round((s.peak - idle) / vehicles[label][0], 2)
                w.writerow(row)
                f.flush()
                print("%s %s %s: %s" % (label, rate, model or "(default)",
                                         {k: row[k] for k in ("frames_s_predicted", "skipped",
                                                              "predicted_per_frame", "p50_ms",
                                                              "p99_ms", "rss_peak_mib",
                                                              "load_before")}), flush=True)
            server.stop(timeout_s=60)


if __name__ == "__main__":
    sys.exit(main())
