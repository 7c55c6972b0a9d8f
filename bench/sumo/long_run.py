#!/usr/bin/python3
"""One long SUMO corridor streamed into one trajpred-server without a pause, to see whether the
server's memory grows over an hour of traffic (docs/BENCHMARKS.md, "Simulated corridors
(SUMO)", "One hour in one stream").

    bench/sumo/long_run.py --bin build/release --models_dir . \
        --fcd hour/fcd.xml.gz --csv long.csv [--rate lockstep] [--model NAME]

It starts a fresh server (127.0.0.1, free ports, the default models), reads its idle VmRSS,
then runs one `trajpred-client replay --sumo_fcd FCD --progress=on` over the whole file: one
stream, so the server's tracks see every vehicle of the hour enter and leave. At
--rate=lockstep (the default) each frame goes out when the previous result is back, which is
the fastest rate at which every frame is predicted; --rate=max would send the hour in seconds
and the server would predict only the newest frames, which tests nothing for an hour.

replay prints a progress line every 5 s of wall time (frames sent, predicted, skipped, and the
latency percentiles since the start). On each line the server's VmRSS, VmHWM and Threads
(/proc/PID/status) and its open fds are sampled, and a CSV row is written. From the rows the
script also prints one line per --bin_min simulated minutes (600 frames a minute): RSS at the
end of the bin and its peak, the percentiles since the start, and the bin's mean frame time,
the wall time between the rows that bracket it divided by the frames predicted in between (in
lockstep frames are sequential, so this is the mean send → result time plus the client's own
work per frame). replay's progress line has no per-interval percentile, so per-bin p50/p99 are
not available; when a simulated minute takes less than 5 s of wall time, a bin of one minute
holds no sample (use --bin_min 5). --summarize prints the summary again from a CSV. At the end
the replay's own report (p50/p90/p99 over every frame) and the server's final figures are printed, and the server is
stopped with SIGTERM and must exit 0.

    bench/sumo/long_run.py --bin ... --models_dir ... --pieces 'hour/min/m*.xml' --csv p.csv

replays instead each file of the glob (scripts/sumo/fcd_tools.py split: one simulated minute
each) as its own stream into the same server, one after the other: each piece's latency
p50/p90/p99 comes from its replay's own report (exact, per minute), and the server's RSS is
read after each piece (and its peak during it). Each piece starts with empty tracks, so its first 3 s predict
nothing; the continuous run above is the one whose tracks see the whole hour.
"""

import argparse
import csv
import glob
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from scale_run import Sampler, parse_replay, start_server  # noqa: E402

LINE = re.compile(r"sent (\d+)/(\d+) frames.*predicted (\d+) \(([\d.]+)/s\), skipped (\d+)"
                  r".*latency p50 ([\d.]+) ms p99 ([\d.]+) ms")


def status(pid):
    out = {}
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            k, _, v = line.partition(":")
            if k in ("VmRSS", "VmHWM", "Threads"):
                out[k] = int(v.split()[0])
    out["fds"] = len(os.listdir("/proc/%d/fd" % pid))
    return out


def load_average():
    with open("/proc/loadavg") as f:
        return f.read().split()[0]


def summarize(rows, bin_min):
    """One line per bin_min simulated minutes (bin_min * 600 frames): the progress row at or
    past the bin's end closes it. Prints the RSS at its end and its peak, the latency
    percentiles since the start that replay printed then, and the bin's mean frame time."""
    print("sim_min  wall_s  rss_mib  rss_max_mib  threads  fds  p50_ms_cum  p99_ms_cum  "
          "mean_frame_ms  load1")
    prev = {"wall_s": 0.0, "predicted": 0, "frames_sent": 0}
    for end in range(bin_min, 61, bin_min):
        i = next((i for i, r in enumerate(rows) if r["frames_sent"] >= end * 600), None)
        if i is None:
            break
        hit = rows[i]
        inside = [r for r in rows[:i + 1] if r["frames_sent"] > prev["frames_sent"]] or [hit]
        frames = hit["predicted"] - prev["predicted"]
        mean_ms = (hit["wall_s"] - prev["wall_s"]) * 1000 / frames if frames else float("nan")
        print("%7s  %6.1f  %7.1f  %11.1f  %7d  %3d  %10.1f  %10.1f  %13.2f  %s" % (
            "%d-%d" % (end - bin_min, end), hit["wall_s"], hit["rss_mib"],
            max(r["rss_mib"] for r in inside), hit["threads"], hit["fds"], hit["p50_ms_cum"],
            hit["p99_ms_cum"], mean_ms, hit["load1"]))
        prev = hit


def from_csv(path, bin_min):
    """The summary again from a CSV this script wrote."""
    rows = []
    with open(path) as f:
        for r in csv.DictReader(f):
            if not r["frames_total"]:
                continue  # the idle row
            rows.append({k: (float(v) if k in ("wall_s", "p50_ms_cum", "p99_ms_cum", "rss_mib",
                                               "hwm_mib", "sim_min") else
                             v if k == "load1" else int(v)) for k, v in r.items()})
    summarize(rows, bin_min)


def run_pieces(a, server, idle):
    """--pieces: one replay per file, in name order, into the same server: per-piece latency
    percentiles from each replay's own report, and the server's RSS after each."""
    paths = sorted(glob.glob(a.pieces))
    fields = ["piece", "sim_min", "wall_s", "frames_s_predicted", "skipped", "frame_errors",
              "predicted_per_frame", "p50_ms", "p90_ms", "p99_ms", "max_ms", "rss_peak_mib",
              "rss_after_mib", "threads", "fds", "load1"]
    start = time.time()
    failed = 0
    print("piece  rss_after_mib  rss_peak_mib  threads  fds  frames/s  p50_ms  p99_ms  load1")
    with open(a.csv, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerow({"piece": "idle", "rss_after_mib": round(idle["VmRSS"] / 1024, 1),
                    "threads": idle["Threads"], "fds": idle["fds"], "load1": load_average()})
        for k, path in enumerate(paths):
            cmd = [os.path.join(a.bin, "client/trajpred-client"), "replay", "--sumo_fcd=" + path,
                   "--target=" + server.target, "--rate=" + a.rate, "--progress=off"]
            if a.model:
                cmd.append("--model=" + a.model)
            with Sampler(server.pid) as sampler:
                r = subprocess.run(cmd, capture_output=True, text=True)
            if r.returncode != 0:
                failed += 1
                print("%s: replay exit %d: %s" % (path, r.returncode, r.stderr.strip()))
            s = status(server.pid)
            row = {k2: v for k2, v in parse_replay(r.stdout).items() if k2 in fields}
            row.update({"piece": os.path.basename(path), "sim_min": k + 1,
                        "wall_s": round(time.time() - start, 1),
                        "rss_peak_mib": round(sampler.peak / 1024, 1),
                        "rss_after_mib": round(s["VmRSS"] / 1024, 1), "threads": s["Threads"],
                        "fds": s["fds"], "load1": load_average()})
            w.writerow(row)
            f.flush()
            print("%5d  %13.1f  %12.1f  %7d  %3d  %8s  %6s  %6s  %s" % (
                k + 1, row["rss_after_mib"], row["rss_peak_mib"], row["threads"], row["fds"],
                row["frames_s_predicted"], row["p50_ms"], row["p99_ms"], row["load1"]),
                flush=True)
            if time.time() - start > a.timeout_s:
                print("timeout after piece %d" % (k + 1))
                failed += 1
                break
    return failed


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--bin", help="the release build directory")
    p.add_argument("--models_dir", help="the checkout whose models/ are served")
    p.add_argument("--fcd", help="the FCD to replay")
    p.add_argument("--csv", required=True, help="write the samples here (with --summarize: read)")
    p.add_argument("--bin_min", type=int, default=5, help="simulated minutes per summary line")
    p.add_argument("--pieces", help="instead of --fcd: a glob of consecutive FCD pieces "
                   "(fcd_tools.py split), one replay each into the same server")
    p.add_argument("--summarize", action="store_true",
                   help="only print the summary of an existing --csv")
    p.add_argument("--rate", default="lockstep")
    p.add_argument("--model", default="")
    p.add_argument("--frames", default="", help="A-B (default: the whole file)")
    p.add_argument("--max_vehicles", type=int, default=10000)
    p.add_argument("--timeout_s", type=float, default=1200,
                   help="stop the replay after this long (default 20 min)")
    a = p.parse_args()
    if a.summarize:
        return from_csv(a.csv, a.bin_min)
    if not ((a.fcd or a.pieces) and a.bin and a.models_dir):
        p.error("--fcd or --pieces, --bin and --models_dir are needed")

    server = start_server(a, tempfile.mkdtemp(prefix="long_run."),
                          "--stream_max_vehicles=%d" % a.max_vehicles)
    time.sleep(2)
    idle = status(server.pid)
    print("server pid %d port %d idle RSS %.1f MiB threads %d fds %d, load %s"
          % (server.pid, server.port, idle["VmRSS"] / 1024, idle["Threads"], idle["fds"],
             load_average()), flush=True)

    if a.pieces:
        failed = run_pieces(a, server, idle)
        code = server.stop(timeout_s=60)
        print("server exit %d; pieces failed %d" % (code, failed))
        return 0 if code == 0 and failed == 0 else 1

    cmd = [os.path.join(a.bin, "client/trajpred-client"), "replay", "--sumo_fcd=" + a.fcd,
           "--target=" + server.target, "--rate=" + a.rate, "--progress=on"]
    if a.model:
        cmd.append("--model=" + a.model)
    if a.frames:
        cmd.append("--frames=" + a.frames)
    print(" ".join(cmd), flush=True)
    start = time.time()
    replay = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    rows = []
    fields = ["wall_s", "frames_sent", "frames_total", "sim_min", "predicted", "skipped",
              "p50_ms_cum", "p99_ms_cum", "rss_mib", "hwm_mib", "threads", "fds", "load1"]
    with open(a.csv, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        s = idle
        w.writerow({"wall_s": 0, "frames_sent": 0, "frames_total": "", "sim_min": 0,
                    "predicted": 0, "skipped": 0, "p50_ms_cum": "", "p99_ms_cum": "",
                    "rss_mib": round(s["VmRSS"] / 1024, 1), "hwm_mib": round(s["VmHWM"] / 1024, 1),
                    "threads": s["Threads"], "fds": s["fds"], "load1": load_average()})
        for line in replay.stderr:
            m = LINE.search(line)
            if not m:
                sys.stderr.write(line)
                continue
            s = status(server.pid)
            row = {"wall_s": round(time.time() - start, 1), "frames_sent": int(m.group(1)),
                   "frames_total": int(m.group(2)), "sim_min": round(int(m.group(1)) / 600, 2),
                   "predicted": int(m.group(3)), "skipped": int(m.group(5)),
                   "p50_ms_cum": float(m.group(6)), "p99_ms_cum": float(m.group(7)),
                   "rss_mib": round(s["VmRSS"] / 1024, 1), "hwm_mib": round(s["VmHWM"] / 1024, 1),
                   "threads": s["Threads"], "fds": s["fds"], "load1": load_average()}
            rows.append(row)
            w.writerow(row)
            f.flush()
            if time.time() - start > a.timeout_s:
                print("timeout: stopping the replay", flush=True)
                replay.send_signal(signal.SIGINT)
    report = replay.stdout.read()
    replay.wait()
    final = status(server.pid)
    print(report, flush=True)

    summarize(rows, a.bin_min)
    rss = [r["rss_mib"] for r in rows]
    if rss:
        print("RSS MiB: idle %.1f, first sample %.1f, last %.1f, max %.1f; VmHWM %.1f; threads "
              "%d -> %d; fds %d -> %d" % (idle["VmRSS"] / 1024, rss[0], rss[-1], max(rss),
                                          final["VmHWM"] / 1024, idle["Threads"],
                                          final["Threads"], idle["fds"], final["fds"]))
    code = server.stop(timeout_s=60)
    print("server exit %d; replay exit %d; wall %.1f s" % (code, replay.returncode,
                                                            time.time() - start))
    return 0 if code == 0 and replay.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
