#!/usr/bin/python3
"""Runs a SUMO scenario through TraCI and streams its traffic into a trajpred server's
SceneStream, scoring the predictions live against where SUMO's vehicles really go.

    PYTHONPATH=build/release/python scripts/sumo/bridge.py --scenario build/corridor \\
        --target 127.0.0.1:50051 --seconds 60 --summary summary.json

Every SUMO step (0.1 s) becomes one SceneFrame: frame_id = the step's index k from 0,
time_us = k * 100,000 (the time SUMO's FCD output gives that step), and every vehicle in the
network with a stable positive int32 id (numbered in order of first appearance),
lane = 1 + floor(lateral / 3.2) with lateral = -y, and, in the API's road frame
(docs/API.md), x = lateral metres and y = longitudinal metres = SUMO x. That relies on the
coordinate contract of scripts/sumo/make_scenario.py (mainline along +x, median at y = 0,
lanes at negative y); positions are SUMO's, the middle of the front bumper.

Scoring: point k of a vehicle's future (t + 0.5 k s) is compared with the vehicle's SUMO
position at that time; RMSE is the root of the mean squared Euclidean error in metres, per
horizon, for the model's and the fallback model's predictions apart, beside the mean signed
error per axis (prediction minus truth: a negative y is a prediction that falls behind). A
vehicle that has left the network before a horizon is not scored there but counted (`left`),
as are the horizons beyond the end of the run (`beyond_end`) and, with --rate max, results
that came after the last 60 s of positions kept (`late`).

Pacing (--rate): `lockstep` (default) sends the next step once the previous frame's result
has arrived, so every frame is answered; `max` steps SUMO as fast as it goes and sends every
frame, so the server predicts the newest and reports the rest as skipped; `Nx` paces the
simulation at N times real time (1x: a live 10 Hz feed).

Exit status: 0 after a complete run, 1 when the server is unreachable, SUMO fails or the
stream fails, 2 on a bad command line.
"""
import argparse
import collections
import contextlib
import json
import math
import os
import queue
import sys
import threading
import time
import xml.etree.ElementTree as ET

import numpy as np

# Without SUMO_HOME, SUMO validates its XML against schemas fetched from the web.
os.environ.setdefault("SUMO_HOME", "/usr/share/sumo")
sys.path.append(os.path.join(os.environ["SUMO_HOME"], "tools"))
try:
    import sumolib
    import traci
    import traci.constants as tcons
except ImportError:
    sys.exit("bridge.py: cannot import traci: install sumo-tools (Debian) or set SUMO_HOME")
try:
    import trajpred_client as tc
except ImportError:
    sys.exit("bridge.py: cannot import trajpred_client: set PYTHONPATH=build/release/python "
             "(cmake --build --preset release --target trajpred_python) or install python/")

LANE_WIDTH_M = 3.2
STEP_S = 0.1
STEPS_PER_POINT = 5  # the future's points are 0.5 s apart
POINTS = 10
HISTORY_STEPS = 600  # truth kept for late results (--rate max): 60 s of simulated time
KINDS = ("model", "fallback")
_END = object()


def sumo_end_time(sumocfg):
    """The <time><end value=...> of a SUMO config, or None."""
    end = ET.parse(sumocfg).getroot().find("time/end")
    return None if end is None else float(end.get("value"))


class Scorer:
    """Squared errors by horizon of every prediction against SUMO's positions.

    observe(step, positions) records where every vehicle is at a step; add(step, kind, ids,
    futures) a frame's predictions. Either may come first: a horizon is scored as soon as both
    the prediction and that step's positions are known."""

    def __init__(self):
        self.sq = {k: np.zeros(POINTS) for k in KINDS}
        self.bias = {k: np.zeros((POINTS, 2)) for k in KINDS}  # summed (x, y) errors
        self.n = {k: np.zeros(POINTS, dtype=np.int64) for k in KINDS}
        self.left = {k: np.zeros(POINTS, dtype=np.int64) for k in KINDS}
        self.late = 0
        self.history = collections.OrderedDict()  # step -> {id: (x, y)}
        self.pending = collections.defaultdict(list)  # step -> [(kind, point, ids, xy)]
        self.step = -1

    def observe(self, step, positions):
        self.step = step
        self.history[step] = positions
        while len(self.history) > HISTORY_STEPS:
            self.history.popitem(last=False)
        for item in self.pending.pop(step, ()):
            self._score(positions, *item)

    def add(self, step, kind, ids, futures):
        for point in range(POINTS):
            due = step + (point + 1) * STEPS_PER_POINT
            item = (kind, point, ids, futures[:, point])
            if due > self.step:
                self.pending[due].append(item)
            elif due in self.history:
                self._score(self.history[due], *item)
            else:
                self.late += len(ids)

    def beyond_end(self):
        return int(sum(len(item[2]) for items in self.pending.values() for item in items))

    def rmse(self, kind):
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.sqrt(self.sq[kind] / self.n[kind])

    def _score(self, positions, kind, point, ids, xy):
        truth = [positions.get(i) for i in ids]
        seen = np.array([t is not None for t in truth])
        if seen.any():
            actual = np.array([t for t in truth if t is not None])
            d = xy[seen] - actual
            self.sq[kind][point] += float(np.sum(d * d))
            self.bias[kind][point] += d.sum(axis=0)
            self.n[kind][point] += int(seen.sum())
        self.left[kind][point] += int((~seen).sum())


class Bridge:
    """One run: SUMO under TraCI on this thread, the stream's results read on another."""

    def __init__(self, args):
        self.args = args
        self.ids = {}  # SUMO id -> stream id
        self.frames = queue.Queue()
        self.results = queue.Queue()
        self.scorer = Scorer()
        self.sent_at = {}
        self.latencies = []
        self.sent = self.answered = self.skipped = self.frame_errors = 0
        self.predictions = collections.Counter()
        self.incomplete = 0
        self.vehicle_rows = 0
        self.most_vehicles = 0
        self.vehicles_now = 0
        self.first_error = None

    def stream_id(self, sumo_id):
        i = self.ids.get(sumo_id)
        if i is None:
            i = self.ids[sumo_id] = len(self.ids) + 1
            if i >= 2**31:
                raise RuntimeError("more than 2^31 - 1 vehicles")
        return i

    def read_results(self, client):
        try:
            for r in client.stream(iter(self.frames.get, None), model=self.args.model,
                                   fallback_model=self.args.fallback_model):
                # The arrival time: the main thread may be stepping SUMO or pacing by then.
                self.results.put((r, time.perf_counter()))
            self.results.put(_END)
        except Exception as e:  # handed to the main thread, which reports it
            self.results.put(e)

    def handle(self, r):
        """Takes one result off the stream; returns False at the stream's end."""
        if r is _END:
            return False
        if isinstance(r, Exception):
            raise r
        r, arrived = r
        self.answered += 1
        self.skipped += r.skipped_frames
        sent = self.sent_at.pop(r.frame_id, None)
        for f in r.skipped_frame_ids:
            self.sent_at.pop(f, None)
        if sent is not None:
            self.latencies.append(arrived - sent)
        if r.error is not None:
            self.frame_errors += 1
            self.first_error = self.first_error or str(r.error)
            return True
        self.incomplete += len(r.incomplete)
        for kind, fallback in zip(KINDS, (False, True)):
            chosen = [(v, p.future) for v, p in r.predictions.items() if p.fallback == fallback]
            if chosen:
                self.predictions[kind] += len(chosen)
                self.scorer.add(r.frame_id, kind, [v for v, _ in chosen],
                                np.stack([f for _, f in chosen]))
        return True

    def run(self):
        a = self.args
        client = tc.Client(a.target, timeout=a.connect_timeout, wire=a.wire)
        try:
            try:
                client.health()
            except tc.TrajpredError as e:
                raise SystemExit(f"bridge.py: cannot reach the trajpred server at {a.target}: "
                                 f"{e}") from None
            self.start_sumo()
            try:
                self.loop(client)
            finally:
                try:
                    traci.close()
                except Exception:  # SUMO already gone: its own error was reported
                    pass
        finally:
            client.close()

    def start_sumo(self):
        a = self.args
        cmd = [a.sumo_binary, "-c", a.sumocfg, "--no-step-log", "true", "--no-warnings", "true",
               "--step-length", f"{STEP_S}"]
        if a.seconds is not None:
            cmd += ["--end", f"{a.seconds:g}"]
        # A port of our own makes traci give up when SUMO exits at once, instead of starting it
        # again on other ports. traci prints its connection retries on stdout, which is the
        # summary's; a failure to connect raises, and is reported, anyway.
        try:
            with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
                traci.start(cmd, port=sumolib.miscutils.getFreeSocketPort(), stdout=devnull)
        except Exception as e:
            raise SystemExit(f"bridge.py: sumo failed to start ({' '.join(cmd)}): {e}") from None

    def loop(self, client):
        a = self.args
        end = a.seconds if a.seconds is not None else sumo_end_time(a.sumocfg)
        last_step = math.inf if end is None else round(end / STEP_S)
        reader = threading.Thread(target=self.read_results, args=(client,), daemon=True)
        reader.start()
        start = time.perf_counter()
        next_line = start + a.progress_s
        step = 0
        open_stream = True
        try:
            while step < last_step:
                try:
                    traci.simulationStep()
                except traci.exceptions.FatalTraCIError as e:
                    raise SystemExit(f"bridge.py: sumo failed at step {step + 1}: {e}") from None
                step += 1
                k = step - 1  # SUMO's FCD labels the state after this step with time k * 0.1 s
                for v in traci.simulation.getDepartedIDList():
                    traci.vehicle.subscribe(v, (tcons.VAR_POSITION,))
                positions = {}
                rows = []
                for v, values in traci.vehicle.getAllSubscriptionResults().items():
                    x, y = values[tcons.VAR_POSITION]
                    i = self.stream_id(v)
                    lateral = -y
                    positions[i] = (lateral, x)
                    rows.append((i, 1 + math.floor(lateral / LANE_WIDTH_M), lateral, x))
                rows.sort()
                self.scorer.observe(k, positions)
                self.vehicles_now = len(rows)
                self.vehicle_rows += len(rows)
                self.most_vehicles = max(self.most_vehicles, len(rows))
                frame = (k, k * round(STEP_S * 1e6),
                         np.array(rows, dtype=np.float64).reshape(-1, 4))
                self.sent_at[k] = time.perf_counter()
                self.frames.put(frame)
                self.sent += 1
                if a.rate == "lockstep":
                    while self.answered + self.skipped < self.sent:
                        if not self.handle(self.results.get()):
                            raise RuntimeError("the stream ended before its last frame")
                else:
                    while not self.results.empty():
                        if not self.handle(self.results.get()):
                            raise RuntimeError("the stream ended before its last frame")
                    if a.rate != "max":
                        wait = start + step * STEP_S / a.rate - time.perf_counter()
                        if wait > 0:
                            time.sleep(wait)
                now = time.perf_counter()
                if now >= next_line:
                    self.progress(step, now - start)
                    next_line = now + a.progress_s
                if end is None and traci.simulation.getMinExpectedNumber() == 0:
                    break
            self.frames.put(None)
            open_stream = False
            while self.handle(self.results.get()):
                pass
        except tc.TrajpredError as e:
            raise SystemExit(f"bridge.py: the stream failed after {self.sent} frames: "
                             f"{e}") from None
        finally:
            if open_stream:
                self.frames.put(None)
        self.elapsed = time.perf_counter() - start
        self.steps = step
        self.progress(step, self.elapsed)

    def progress(self, step, elapsed):
        rmse = self.scorer.rmse("model")
        shown = " ".join(f"{s}s {rmse[2 * s - 1]:.2f}" for s in range(1, 6))
        print(f"sim {step * STEP_S:7.1f} s  vehicles {self.vehicles_now:4d}  predictions "
              f"{sum(self.predictions.values()):8d}  frames answered {self.answered}/"
              f"{self.sent}  {self.sent / max(elapsed, 1e-9):6.1f} frames/s  RMSE m {shown}",
              file=sys.stderr, flush=True)

    def summary(self):
        lat = np.array(self.latencies) * 1e3
        s = self.scorer

        def horizons(kind):
            rmse = s.rmse(kind)
            return {f"{0.5 * (p + 1):.1f}": {
                "rmse_m": None if not np.isfinite(rmse[p]) else round(float(rmse[p]), 4),
                "mean_error_x_m": round(float(s.bias[kind][p][0] / s.n[kind][p]), 4)
                if s.n[kind][p] else None,
                "mean_error_y_m": round(float(s.bias[kind][p][1] / s.n[kind][p]), 4)
                if s.n[kind][p] else None,
                "n": int(s.n[kind][p]), "left": int(s.left[kind][p])} for p in range(POINTS)}

        return {
            "scenario": self.args.sumocfg, "target": self.args.target, "model": self.args.model,
            "fallback_model": self.args.fallback_model, "wire": self.args.wire,
            "rate": "lockstep" if self.args.rate == "lockstep" else
                    ("max" if self.args.rate == "max" else f"{self.args.rate:g}x"),
            "simulated_s": round(self.steps * STEP_S, 3), "wall_s": round(self.elapsed, 3),
            "frames_sent": self.sent, "frames_answered": self.answered,
            "frames_skipped": self.skipped, "frame_errors": self.frame_errors,
            "first_frame_error": self.first_error,
            "frames_per_s": round(self.sent / max(self.elapsed, 1e-9), 2),
            "vehicles": len(self.ids),
            "vehicles_per_frame": round(self.vehicle_rows / max(self.sent, 1), 2),
            "most_vehicles_in_a_frame": self.most_vehicles,
            "predictions": {k: int(self.predictions[k]) for k in KINDS},
            "incomplete": self.incomplete,
            "rmse_by_horizon_s": {k: horizons(k) for k in KINDS},
            "not_scored": {"left": {k: int(s.left[k].sum()) for k in KINDS},
                           "beyond_end": s.beyond_end(), "late": s.late},
            "frame_latency_ms": {
                "p50": round(float(np.percentile(lat, 50)), 3) if len(lat) else None,
                "p99": round(float(np.percentile(lat, 99)), 3) if len(lat) else None,
                "n": len(lat)},
        }


def parse_rate(text):
    if text in ("lockstep", "max"):
        return text
    try:
        factor = float(text[:-1]) if text.endswith("x") else math.nan
    except ValueError:
        factor = math.nan
    if not 0 < factor < math.inf:
        raise argparse.ArgumentTypeError(f"expected lockstep, max or a factor such as 1x, got "
                                         f"{text!r}")
    return factor


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--scenario", help="a directory written by make_scenario.py")
    where.add_argument("--sumocfg", help="a SUMO config (its net must keep the contract)")
    p.add_argument("--target", default="127.0.0.1:50051", help="the trajpred server")
    p.add_argument("--model", default="", help="registry name (default: the server's)")
    p.add_argument("--fallback_model", default="",
                   help="answers vehicles without a complete neighbourhood (vanilla_lstm, "
                        "constant_velocity; default: none, they are only listed)")
    p.add_argument("--seconds", type=float, help="simulated seconds (default: the config's end)")
    p.add_argument("--wire", choices=("typed", "packed"), default="typed",
                   help="how frames' vehicles travel (results are typed either way)")
    p.add_argument("--rate", type=parse_rate, default="lockstep",
                   help="lockstep (default), max, or a real-time factor such as 1x")
    p.add_argument("--summary", help="write the JSON summary here (it is printed too)")
    p.add_argument("--progress_s", type=float, default=2.0,
                   help="wall seconds between live lines on stderr (default 2)")
    p.add_argument("--connect_timeout", type=float, default=5.0,
                   help="seconds the first call to the server may take (default 5)")
    p.add_argument("--sumo_binary", default="sumo", help="sumo, or sumo-gui to watch")
    args = p.parse_args()
    if args.scenario:
        args.sumocfg = os.path.join(args.scenario, "scenario.sumocfg")
    if not os.path.isfile(args.sumocfg):
        p.error(f"no SUMO config at {args.sumocfg}")
    if args.seconds is not None and not 0 < args.seconds <= 86400:
        p.error(f"--seconds: expected 0 < seconds <= 86400, got {args.seconds:g}")
    bridge = Bridge(args)
    bridge.run()
    summary = bridge.summary()
    text = json.dumps(summary, indent=2)
    if args.summary:
        with open(args.summary, "w") as f:
            f.write(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
