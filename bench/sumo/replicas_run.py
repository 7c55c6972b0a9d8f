#!/usr/bin/python3
"""Several SceneStream streams, one per corridor section, spread over server replicas
(docs/BENCHMARKS.md, "Simulated corridors (SUMO)", sections over replicas).

    bench/sumo/replicas_run.py --bin build/release --models_dir . --replicas 2 \
        --fcd s0.xml,s1.xml,s2.xml,s3.xml --rate 1x --frames 0-599 --csv replicas.csv

It starts --replicas servers on 127.0.0.1 (free ports, the default models), then one
`trajpred-client replay --sumo_fcd` per section file, all at once, each with
--target=ipv4:127.0.0.1:A,127.0.0.1:B,... (round_robin: each replay's channel connects to
every replica and its stream goes to whichever it picks; a stream then stays on its replica,
which holds its tracks); with --placement=static, section k goes to replica k mod N instead,
the way a traffic centre would pin its sections. When they are done it reads each replica's
/metrics for the frames it received (trajpred_stream_frames_received_total), which shows where the streams went, and
writes one CSV row per stream (frames/s predicted, vehicles predicted per frame, latency
p50/p90/p99, frames skipped) and prints the total predicted vehicles per second: the sum
over the streams of vehicles per predicted frame times frames predicted per second.
"""

import argparse
import csv
import os
import re
import subprocess
import sys
import tempfile
import time
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from scale_run import load_average, parse_replay, rss_kib, start_server  # noqa: E402


def frames_received(metrics_port):
    text = urllib.request.urlopen("http://127.0.0.1:%d/metrics" % metrics_port).read().decode()
    return sum(float(m.group(1)) for m in
               re.finditer(r"^trajpred_stream_frames_received_total(?:\{[^}]*\})? (\S+)$", text,
                           re.M))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--bin", required=True)
    p.add_argument("--models_dir", required=True)
    p.add_argument("--replicas", type=int, default=2)
    p.add_argument("--fcd", required=True, help="one FCD file per section, comma-separated")
    p.add_argument("--rate", default="1x")
    p.add_argument("--frames", default="0-599")
    p.add_argument("--model", default="")
    p.add_argument("--lb_policy", default="round_robin")
    p.add_argument("--placement", default="balanced", choices=("balanced", "static"),
                   help="balanced: every replay gets the list of replicas (--lb_policy picks); "
                   "static: section k's replay gets replica k mod --replicas alone")
    p.add_argument("--max_vehicles", type=int, default=20000)
    p.add_argument("--server_flag", action="append", default=[])
    p.add_argument("--csv", required=True)
    a = p.parse_args()

    tmp = tempfile.mkdtemp(prefix="replicas_run.")
    servers = [start_server(a, tmp, "--stream_max_vehicles=%d" % a.max_vehicles, *a.server_flag,
                            name="server%d" % i) for i in range(a.replicas)]
    time.sleep(2)
    target = "ipv4:" + ",".join(s.target for s in servers)
    print("replicas %s, idle RSS MiB %s, load %s" % (
        target, [round(rss_kib(s.pid) / 1024, 1) for s in servers], load_average()),
        flush=True)
    procs = []
    t0 = time.time()
    for k, path in enumerate(a.fcd.split(",")):
        if a.placement == "static":
            route = ["--target=" + servers[k % len(servers)].target]
        else:
            route = ["--target=" + target, "--lb_policy=" + a.lb_policy]
        cmd = [os.path.join(a.bin, "client/trajpred-client"), "replay", "--sumo_fcd=" + path,
               "--rate=" + a.rate, "--frames=" + a.frames, "--progress=off"] + route
        if a.model:
            cmd.append("--model=" + a.model)
        procs.append((path, cmd, subprocess.Popen(cmd, stdout=subprocess.PIPE,
                                                  stderr=subprocess.PIPE, text=True)))
    peak = [0] * len(servers)
    while any(pr.poll() is None for _, _, pr in procs):
        peak = [max(pk, rss_kib(s.pid)) for pk, s in zip(peak, servers)]
        time.sleep(0.2)
    wall = time.time() - t0
    load_after = load_average()
    rows = []
    for path, cmd, pr in procs:
        out, err = pr.communicate()
        if pr.returncode != 0:
            print("%s failed (%d): %s" % (path, pr.returncode, err.strip()), file=sys.stderr)
        r = parse_replay(out)
        r["fcd"] = path
        rows.append(r)
    received = [frames_received(s.metrics_port) for s in servers]
    with open(a.csv, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["fcd"] + list(parse_replay("").keys()))
        w.writeheader()
        w.writerows(rows)
    total = 0.0
    for r in rows:
        vps = (r["predicted_per_frame"] or 0) * (r["frames_s_predicted"] or 0)
        total += vps
        print("%s: %s frames/s predicted, %s vehicles/frame predicted (%s incomplete), skipped "
              "%s, latency p50 %s p90 %s p99 %s ms, %.0f vehicles/s" % (
                  r["fcd"], r["frames_s_predicted"], r["predicted_per_frame"],
                  r["incomplete_per_frame"], r["skipped"], r["p50_ms"], r["p90_ms"], r["p99_ms"],
                  vps))
    print("total %.0f predicted vehicles/s over %d streams; frames received per replica %s; "
          "peak RSS MiB per replica %s; wall %.1f s; load after %s" % (
              total, len(rows), [int(x) for x in received],
              [round(x / 1024, 1) for x in peak], wall, load_after))
    for s in servers:
        s.stop(timeout_s=60)


if __name__ == "__main__":
    sys.exit(main())
