#!/usr/bin/python3
"""Generates a simulated freeway corridor for SUMO from a seed: net, demand, config, and
optionally the floating car data (FCD) of one run.

    scripts/sumo/make_scenario.py --preset small --seed 1 --out build/corridor --fcd

The corridor: 5 mainline lanes, 3.2 m wide, running along +x; an on-ramp joining on the right
with an acceleration (auxiliary) lane, and further on an off-ramp leaving on the right after a
deceleration lane. Demand ramps linearly from the low to the high mainline rate over the
duration (free flow first, congestion at the merge later), plus on-ramp demand. Vehicles use
SUMO's default lane-change model LC2013 with --lanechange.duration, so that a lane change is a
continuous lateral motion rather than a jump; the step length is 0.1 s.

Coordinate contract (what trajpred's SUMO FCD reader and scripts/sumo/bridge.py rely on;
checked on every net this script writes):

- SUMO x is the longitudinal position: the mainline starts at x = 0 and runs along +x to
  x = length_m. Net coordinates are the ones written here (netconvert runs with
  --offset.disable-normalization).
- y = 0 is the median side: the left border of the leftmost mainline lane. Lanes lie at
  negative y; lateral = -y, and lane k counted from the median (k = 1 leftmost) occupies
  lateral (k - 1) * 3.2 .. k * 3.2 m, so lane = 1 + floor(-y / 3.2).
- Lane 6 is the auxiliary lane (acceleration lane after the on-ramp, deceleration lane before
  the off-ramp); the ramps join and leave beyond it, at more negative y.
- FCD positions are SUMO's vehicle position: the middle of the front bumper.

Randomness: from --seed alone. SUMO's draws (arrivals, vehicle types, speed factors, driver
imperfection) use it, and so do the --driver_types this script draws (random.Random(seed)), so
the same flags give byte-identical files. SUMO's own
"generated on" header comment (a date and the command line) is left out of the files written.
"""
import argparse
import gzip
import json
import math
import os
import random
import shutil
import subprocess
import tempfile
import time
import xml.etree.ElementTree as ET

# Without SUMO_HOME, SUMO validates its XML against schemas fetched from the web.
os.environ.setdefault("SUMO_HOME", "/usr/share/sumo")

LANE_WIDTH_M = 3.2
MAINLINE_LANES = 5
MAINLINE_SPEED_MS = 29.0  # ~105 km/h, the US-101 limit
RAMP_SPEED_MS = 22.0
RAMP_LENGTH_M = 300.0
RAMP_OFFSET_M = 30.0  # how far right of the auxiliary lane a ramp's far end lies

PRESETS = {
    "small": {"length_m": 1500.0, "duration_s": 120.0},
    "large": {"length_m": 5000.0, "duration_s": 600.0},
    "xlarge": {"length_m": 8000.0, "duration_s": 1800.0},
    # Calibrated against the shared NGSIM chunk (docs/SUMO.md, "Calibrating against the chunk"):
    # demand above what the slower road after the off-ramp carries makes the queue, drivers
    # differ, the sublane model lets them wander within their lane.
    "us101": {"length_m": 2000.0, "duration_s": 240.0, "demand": "2200-2200",
              "ramp_demand": "800-800", "downstream_speed_ms": 14.0, "driver_types": 24,
              "lateral_resolution_m": 0.8, "lc_sigma": 0.8},
}
DEFAULTS = {"length_m": 3000.0, "duration_s": 300.0, "demand": "1500-2200",
            "ramp_demand": "600-1500", "exit_fraction": 0.1, "truck_fraction": 0.08,
            "interval_s": 30.0, "lanechange_duration_s": 3.0, "drop_lanes": 0,
            "driver_types": 0, "lateral_resolution_m": 0.0, "lc_sigma": 0.0,
            "downstream_speed_ms": MAINLINE_SPEED_MS}


def parse_range(text, what):
    """'LO-HI' or 'X' (LO = HI) veh/h, both >= 0."""
    parts = text.split("-")
    try:
        lo, hi = (float(parts[0]), float(parts[-1])) if len(parts) <= 2 else (None, None)
    except ValueError:
        lo = hi = None
    if lo is None or not (0 <= lo < math.inf and 0 <= hi < math.inf):
        raise SystemExit(f"make_scenario.py: --{what}: expected LO-HI in veh/h, got {text!r}")
    return lo, hi


class Layout:
    """Where things are on the corridor, in metres along x."""

    def __init__(self, length_m):
        self.length = length_m
        self.merge = round(0.25 * length_m, 1)
        self.aux_end = round(self.merge + min(300.0, 0.15 * length_m), 1)
        self.diverge = round(0.75 * length_m, 1)
        self.decel_start = round(self.diverge - min(200.0, 0.1 * length_m), 1)
        if not RAMP_LENGTH_M < self.merge < self.aux_end < self.decel_start < self.diverge \
                < length_m - 100:
            raise SystemExit(f"make_scenario.py: --length_m {length_m} is too short for the "
                             "ramps (at least 1200 m)")

    def as_dict(self):
        return {"length_m": self.length, "on_ramp_merge_x_m": self.merge,
                "auxiliary_lane_end_x_m": self.aux_end,
                "deceleration_lane_start_x_m": self.decel_start,
                "off_ramp_diverge_x_m": self.diverge}


def write_xml(path, root):
    ET.indent(root)
    ET.ElementTree(root).write(path, encoding="UTF-8", xml_declaration=True)


def write_network_sources(out, layout, drop_lanes, downstream_speed_ms):
    aux_y = -MAINLINE_LANES * LANE_WIDTH_M  # the auxiliary lane's left border
    nodes = ET.Element("nodes")
    for node_id, x in (("start", 0.0), ("merge", layout.merge), ("aux_end", layout.aux_end),
                       ("decel_start", layout.decel_start), ("diverge", layout.diverge),
                       ("end", layout.length)):
        ET.SubElement(nodes, "node", id=node_id, x=f"{x:.2f}", y="0.00", type="priority")
    ramp_y = aux_y - RAMP_OFFSET_M
    ET.SubElement(nodes, "node", id="on_start", x=f"{layout.merge - RAMP_LENGTH_M:.2f}",
                  y=f"{ramp_y:.2f}", type="priority")
    ET.SubElement(nodes, "node", id="off_end", x=f"{layout.diverge + RAMP_LENGTH_M:.2f}",
                  y=f"{ramp_y:.2f}", type="priority")
    write_xml(os.path.join(out, "corridor.nod.xml"), nodes)

    edges = ET.Element("edges")

    def edge(edge_id, src, dst, lanes, speed, shape=None):
        e = ET.SubElement(edges, "edge", id=edge_id, to=dst, numLanes=str(lanes),
                          speed=f"{speed:.2f}", width=f"{LANE_WIDTH_M:.2f}",
                          spreadType="right", priority="2" if lanes > 1 else "1")
        e.set("from", src)
        if shape:
            e.set("shape", " ".join(f"{x:.2f},{y:.2f}" for x, y in shape))

    edge("main_in", "start", "merge", MAINLINE_LANES, MAINLINE_SPEED_MS)
    edge("main_aux", "merge", "aux_end", MAINLINE_LANES + 1, MAINLINE_SPEED_MS)
    edge("main_mid", "aux_end", "decel_start", MAINLINE_LANES, MAINLINE_SPEED_MS)
    edge("main_decel", "decel_start", "diverge", MAINLINE_LANES + 1, MAINLINE_SPEED_MS)
    edge("main_out", "diverge", "end", MAINLINE_LANES - drop_lanes, downstream_speed_ms)
    # The ramps' shapes end on the auxiliary lane's left border rather than at the merge and
    # diverge nodes (y = 0), so that they join the corridor on its right, beside lane 6.
    edge("on_ramp", "on_start", "merge", 1, RAMP_SPEED_MS,
         shape=[(layout.merge - RAMP_LENGTH_M, ramp_y), (layout.merge, aux_y)])
    edge("off_ramp", "diverge", "off_end", 1, RAMP_SPEED_MS,
         shape=[(layout.diverge, aux_y), (layout.diverge + RAMP_LENGTH_M, ramp_y)])
    write_xml(os.path.join(out, "corridor.edg.xml"), edges)

    # SUMO numbers lanes from the right (index 0); the mainline's indices 0..4 are lanes 5..1.
    # The auxiliary lane is index 0 of the 6-lane edges: it ends at aux_end (its vehicles must
    # merge left before) and it is the only way onto the off-ramp.
    cons = ET.Element("connections")

    def connect(src, dst, src_lane, dst_lane):
        c = ET.SubElement(cons, "connection", to=dst, fromLane=str(src_lane),
                          toLane=str(dst_lane))
        c.set("from", src)

    # With drop_lanes, the rightmost mainline lanes end at the diverge: their through vehicles
    # must merge left before it, the bottleneck that makes the queue.
    for i in range(MAINLINE_LANES):
        connect("main_in", "main_aux", i, i + 1)
        connect("main_aux", "main_mid", i + 1, i)
        connect("main_mid", "main_decel", i, i + 1)
        if i >= drop_lanes:
            connect("main_decel", "main_out", i + 1, i - drop_lanes)
    connect("on_ramp", "main_aux", 0, 0)
    connect("main_decel", "off_ramp", 0, 0)
    write_xml(os.path.join(out, "corridor.con.xml"), cons)


def copy_without_header(src, dst, compress=False, count=False):
    """Copies SUMO's output file src to dst without SUMO's leading "generated on" comment
    (a date and the command line, the only bytes that differ between runs of the same seed).
    With count: returns (timesteps, vehicle rows, most vehicles in one timestep) of an FCD."""
    opener = (lambda p: gzip.GzipFile(p, "wb", compresslevel=6, mtime=0)) if compress \
        else (lambda p: open(p, "wb"))
    steps = rows = most = current = 0
    with open(src, "rb") as fin, opener(dst) as fout:
        line = fin.readline()
        while line and not line.lstrip().startswith(b"<!-- generated on"):
            fout.write(line)
            line = fin.readline()
        while line and b"-->" not in line:
            line = fin.readline()
        line = fin.readline()
        while line.strip() == b"":
            line = fin.readline()
        fout.write(line)
        if not count:
            shutil.copyfileobj(fin, fout, 1 << 20)
            return None
        for line in fin:
            fout.write(line)
            s = line.lstrip()
            if s.startswith(b"<vehicle "):
                current += 1
            elif s.startswith(b"<timestep"):
                most = max(most, current)
                rows += current
                steps += 1
                current = 0
        most = max(most, current)
        rows += current
    return steps, rows, most


def build_net(out):
    raw = os.path.join(out, "corridor.net.raw.xml")
    cmd = ["netconvert", "--node-files", "corridor.nod.xml", "--edge-files", "corridor.edg.xml",
           "--connection-files", "corridor.con.xml", "--output-file", raw,
           "--offset.disable-normalization", "true", "--no-turnarounds", "true",
           "--default.lanewidth", f"{LANE_WIDTH_M}"]
    run(cmd, out, "netconvert")
    copy_without_header(raw, os.path.join(out, "corridor.net.xml"))
    os.remove(raw)


def check_contract(out, layout):
    """Raises SystemExit unless the net's lanes lie where the module docstring says: every
    lane of the corridor (junction lanes included, the ramps' own excepted) is straight along
    +x at the centre of its lane number, within 0 <= x <= length_m, and 3.2 m wide."""
    root = ET.parse(os.path.join(out, "corridor.net.xml")).getroot()
    ramps = {"on_ramp", "off_ramp"}
    ramp_vias = {c.get("via") for c in root.iter("connection")
                 if c.get("from") in ramps or c.get("to") in ramps}
    centres = {round(-(k - 0.5) * LANE_WIDTH_M, 2): k for k in range(1, MAINLINE_LANES + 2)}
    problems = []
    xs = []
    for e in root.iter("edge"):
        if e.get("id") in ramps:
            continue
        for lane in e.findall("lane"):
            if lane.get("id") in ramp_vias:
                continue
            points = [tuple(map(float, p.split(","))) for p in lane.get("shape").split()]
            ys = {y for _, y in points}
            xs += [x for x, _ in points]
            if len(ys) != 1 or round(ys.pop(), 2) not in centres:
                problems.append(f"{lane.get('id')}: {lane.get('shape')} is not at a lane centre")
            elif e.get("function") != "internal":
                k = len(e.findall("lane")) - int(lane.get("index"))  # 1 = leftmost
                if centres[round(points[0][1], 2)] != k:
                    problems.append(f"{lane.get('id')}: at y = {points[0][1]}, not lane {k}")
            if abs(float(lane.get("width", LANE_WIDTH_M)) - LANE_WIDTH_M) > 1e-9:
                problems.append(f"{lane.get('id')}: width {lane.get('width')}")
    if min(xs) != 0.0 or max(xs) != layout.length:
        problems.append(f"the mainline spans x = {min(xs)} .. {max(xs)}, not 0 .. "
                        f"{layout.length}")
    if problems:
        raise SystemExit("make_scenario.py: the net breaks the coordinate contract:\n  "
                         + "\n  ".join(problems[:10]))


CAR = {"vClass": "passenger", "length": "4.8", "accel": "2.6", "decel": "4.5", "sigma": "0.5",
       "maxSpeed": "38", "lcStrategic": "1.0"}
TRUCK = {"vClass": "truck", "length": "12.0", "accel": "1.2", "decel": "4.0", "sigma": "0.5",
         "maxSpeed": "27", "lcStrategic": "1.0"}


def write_vtypes(root, args):
    """The vehicle types, in one vTypeDistribution "mix" that SUMO draws each vehicle's type
    from. Without --driver_types, one car and one truck type. With N, N driver types (one in
    eight a truck), each with its own desired-speed factor, imperfection (sigma), reaction time
    (tau) and lane-change eagerness, drawn here from --seed; SUMO's speedDev spreads the speed
    factor further per vehicle."""
    types = []
    if args.driver_types == 0:
        types = [("car", CAR, 1 - args.truck_fraction), ("truck", TRUCK, args.truck_fraction)]
    else:
        rng = random.Random(args.seed)
        trucks = max(1, args.driver_types // 8)
        cars = args.driver_types - trucks
        for k in range(args.driver_types):
            base, p = (CAR, (1 - args.truck_fraction) / cars) if k < cars \
                else (TRUCK, args.truck_fraction / trucks)
            attrs = dict(base)
            attrs.update({"speedFactor": f"{rng.uniform(0.9, 1.1):.3f}", "speedDev": "0.1",
                          "sigma": f"{rng.uniform(0.2, 0.8):.3f}",
                          "tau": f"{rng.uniform(0.7, 1.5):.3f}",
                          "lcAssertive": f"{rng.uniform(0.8, 2.0):.3f}",
                          "lcSpeedGain": f"{rng.uniform(0.5, 2.0):.3f}",
                          "lcCooperative": f"{rng.uniform(0.6, 1.0):.3f}"})
            types.append((f"{'car' if k < cars else 'truck'}{k}", attrs, p))
    for type_id, attrs, _ in types:
        if args.lateral_resolution_m > 0:
            # The sublane model: lcSigma is the driver's lateral imperfection within the lane.
            attrs = dict(attrs, lcSigma=f"{args.lc_sigma:g}", maxSpeedLat="1.0")
        ET.SubElement(root, "vType", id=type_id, **attrs)
    mix = ET.SubElement(root, "vTypeDistribution", id="mix")
    mix.set("vTypes", " ".join(t for t, _, _ in types))
    mix.set("probabilities", " ".join(f"{p:.4f}" for _, _, p in types))


def write_demand(out, args):
    lo, hi = parse_range(args.demand, "demand")
    ramp_lo, ramp_hi = parse_range(args.ramp_demand, "ramp_demand")
    root = ET.Element("routes")
    write_vtypes(root, args)
    main = "main_in main_aux main_mid main_decel"
    routes = {"through": f"{main} main_out", "exit": f"{main} off_ramp",
              "ramp_through": "on_ramp main_aux main_mid main_decel main_out",
              "ramp_exit": "on_ramp main_aux main_mid main_decel off_ramp"}
    for name, edges in (("mainline", ("through", "exit")), ("ramp", ("ramp_through",
                                                                     "ramp_exit"))):
        dist = ET.SubElement(root, "routeDistribution", id=name)
        for route, p in zip(edges, (1 - args.exit_fraction, args.exit_fraction)):
            ET.SubElement(dist, "route", id=route, edges=routes[route], probability=f"{p:.4f}")
    # One flow per lane and interval: SUMO's "probability" (per second, drawn every step)
    # gives random arrivals from --seed, and one flow per lane keeps it below 1.
    intervals = max(1, round(args.duration_s / args.interval_s))
    flows = []
    expected = 0.0
    for i in range(intervals):
        begin = args.duration_s * i / intervals
        end = args.duration_s * (i + 1) / intervals
        f = (i + 0.5) / intervals
        rate = lo + (hi - lo) * f
        ramp_rate = ramp_lo + (ramp_hi - ramp_lo) * f
        for lane in range(MAINLINE_LANES):
            flows.append((begin, f"main{lane + 1}_{i}", "mainline", str(MAINLINE_LANES - 1 - lane),
                          rate, end))
        flows.append((begin, f"ramp_{i}", "ramp", "0", ramp_rate, end))
        expected += (MAINLINE_LANES * rate + ramp_rate) * (end - begin) / 3600
    for begin, flow_id, route, lane, rate, end in flows:
        if rate <= 0:
            continue
        if rate >= 3600:
            raise SystemExit(f"make_scenario.py: {rate:.0f} veh/h on one lane is more than one "
                             "vehicle a second")
        ET.SubElement(root, "flow", id=flow_id, type="mix", route=route, begin=f"{begin:.1f}",
                      end=f"{end:.1f}", probability=f"{rate / 3600:.6f}", departLane=lane,
                      departSpeed="desired", departPos="base")
    write_xml(os.path.join(out, "corridor.rou.xml"), root)
    return expected


def write_config(out, args):
    root = ET.Element("configuration")
    inp = ET.SubElement(root, "input")
    ET.SubElement(inp, "net-file", value="corridor.net.xml")
    ET.SubElement(inp, "route-files", value="corridor.rou.xml")
    t = ET.SubElement(root, "time")
    ET.SubElement(t, "begin", value="0")
    ET.SubElement(t, "end", value=f"{args.duration_s:g}")
    ET.SubElement(t, "step-length", value="0.1")
    proc = ET.SubElement(root, "processing")
    if args.lateral_resolution_m > 0:
        # Lane changes are then lateral motion at up to maxSpeedLat, not a fixed duration.
        ET.SubElement(proc, "lateral-resolution", value=f"{args.lateral_resolution_m:g}")
    else:
        ET.SubElement(proc, "lanechange.duration", value=f"{args.lanechange_duration_s:g}")
    # A vehicle stuck at the end of the auxiliary lane waits for a gap instead of jumping
    # ahead (a teleport would be a jump in its track).
    ET.SubElement(proc, "time-to-teleport", value="-1")
    ET.SubElement(ET.SubElement(root, "random_number"), "seed", value=str(args.seed))
    report = ET.SubElement(root, "report")
    ET.SubElement(report, "no-step-log", value="true")
    ET.SubElement(report, "duration-log.statistics", value="true")
    write_xml(os.path.join(out, "scenario.sumocfg"), root)


def run(cmd, cwd, what):
    try:
        p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    except FileNotFoundError:
        raise SystemExit(f"make_scenario.py: {cmd[0]} not found (Debian: apt-get install sumo; "
                         "SUMO_HOME=/usr/share/sumo)") from None
    if p.returncode != 0:
        raise SystemExit(f"make_scenario.py: {what} failed (exit {p.returncode}):\n"
                         f"{p.stderr.strip() or p.stdout.strip()}")
    return p


def run_sumo(out, compress):
    with tempfile.TemporaryDirectory(dir=out) as tmp:
        raw = os.path.join(tmp, "fcd.xml")
        stats = os.path.join(tmp, "stats.xml")
        run(["sumo", "-c", "scenario.sumocfg", "--fcd-output", raw, "--statistic-output",
             stats, "--no-warnings", "true"], out, "sumo")
        name = "fcd.xml.gz" if compress else "fcd.xml"
        for stale in ("fcd.xml", "fcd.xml.gz"):
            if os.path.exists(os.path.join(out, stale)):
                os.remove(os.path.join(out, stale))
        steps, rows, most = copy_without_header(raw, os.path.join(out, name), compress,
                                                count=True)
        vehicles = ET.parse(stats).getroot().find("vehicles").attrib
    return name, steps, rows, most, vehicles


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, help="directory to write the scenario into")
    p.add_argument("--seed", type=int, default=1, help="SUMO's --seed (default 1)")
    p.add_argument("--preset", choices=sorted(PRESETS),
                   help="small: 1.5 km, 120 s; large: 5 km, 600 s; xlarge: 8 km, 1800 s; "
                        "us101: 2 km, 240 s, calibrated against the NGSIM chunk "
                        "(flags given override it)")
    p.add_argument("--length_m", type=float, help=f"corridor length (default "
                                                  f"{DEFAULTS['length_m']:g})")
    p.add_argument("--duration_s", type=float,
                   help=f"simulated seconds (default {DEFAULTS['duration_s']:g})")
    p.add_argument("--demand", help="mainline veh/h/lane, LO-HI: rises linearly from LO to HI "
                                    f"over the duration (default {DEFAULTS['demand']})")
    p.add_argument("--ramp_demand", help="on-ramp veh/h, LO-HI (default "
                                         f"{DEFAULTS['ramp_demand']})")
    p.add_argument("--exit_fraction", type=float,
                   help=f"share taking the off-ramp (default {DEFAULTS['exit_fraction']})")
    p.add_argument("--truck_fraction", type=float,
                   help=f"share of trucks (default {DEFAULTS['truck_fraction']})")
    p.add_argument("--interval_s", type=float,
                   help=f"demand step length (default {DEFAULTS['interval_s']:g})")
    p.add_argument("--lanechange_duration_s", type=float,
                   help=f"SUMO's --lanechange.duration (default "
                        f"{DEFAULTS['lanechange_duration_s']:g})")
    p.add_argument("--drop_lanes", type=int,
                   help="mainline lanes (from the right) that end at the off-ramp's diverge: "
                        "a lane-drop bottleneck (default 0)")
    p.add_argument("--downstream_speed_ms", type=float,
                   help="speed limit after the off-ramp's diverge: below the mainline's "
                        f"{MAINLINE_SPEED_MS:g} m/s, a bottleneck whose queue runs at about "
                        "that speed (default the mainline's)")
    p.add_argument("--driver_types", type=int,
                   help="number of driver types drawn from --seed (speed factor, sigma, tau, "
                        "lane-change eagerness); 0 = one car and one truck type (default 0)")
    p.add_argument("--lateral_resolution_m", type=float,
                   help="SUMO's sublane model at this resolution (0 = off, the default)")
    p.add_argument("--lc_sigma", type=float,
                   help="with the sublane model: lateral imperfection within the lane (default 0)")
    p.add_argument("--fcd", nargs="?", const="xml", choices=("xml", "gz"),
                   help="also run SUMO and write OUT/fcd.xml (or fcd.xml.gz with --fcd gz)")
    args = p.parse_args()
    preset = PRESETS.get(args.preset, {})
    for key, value in DEFAULTS.items():
        if getattr(args, key) is None:
            setattr(args, key, preset.get(key, value))
    if not (0 < args.duration_s <= 86400 and 0 <= args.exit_fraction <= 1
            and 0 <= args.truck_fraction <= 1 and args.interval_s > 0
            and args.lanechange_duration_s > 0 and 0 <= args.drop_lanes < MAINLINE_LANES
            and 0 <= args.driver_types <= 1000 and 0 <= args.lateral_resolution_m < LANE_WIDTH_M
            and args.lc_sigma >= 0 and 1 <= args.downstream_speed_ms <= MAINLINE_SPEED_MS):
        raise SystemExit("make_scenario.py: --duration_s, --exit_fraction, --truck_fraction, "
                         "--interval_s, --lanechange_duration_s, --drop_lanes, --driver_types, "
                         "--lateral_resolution_m or --lc_sigma is out of range")
    layout = Layout(args.length_m)
    # netconvert and sumo run inside the scenario directory, so every path given to them must
    # hold from there: a relative --out would not.
    args.out = os.path.abspath(args.out)
    os.makedirs(args.out, exist_ok=True)
    started = time.monotonic()
    write_network_sources(args.out, layout, args.drop_lanes, args.downstream_speed_ms)
    build_net(args.out)
    check_contract(args.out, layout)
    expected = write_demand(args.out, args)
    write_config(args.out, args)
    description = {"seed": args.seed, "duration_s": args.duration_s,
                   "step_length_s": 0.1, "lane_width_m": LANE_WIDTH_M,
                   "mainline_lanes": MAINLINE_LANES, "demand_veh_h_lane": args.demand,
                   "ramp_demand_veh_h": args.ramp_demand, "exit_fraction": args.exit_fraction,
                   "truck_fraction": args.truck_fraction,
                   "lanechange_duration_s": args.lanechange_duration_s,
                   "drop_lanes": args.drop_lanes, "downstream_speed_ms": args.downstream_speed_ms,
                   "driver_types": args.driver_types,
                   "lateral_resolution_m": args.lateral_resolution_m, "lc_sigma": args.lc_sigma,
                   **layout.as_dict()}
    with open(os.path.join(args.out, "scenario.json"), "w") as f:
        json.dump(description, f, indent=2)
        f.write("\n")
    written = ["corridor.nod.xml", "corridor.edg.xml", "corridor.con.xml", "corridor.net.xml",
               "corridor.rou.xml", "scenario.sumocfg", "scenario.json"]
    print(f"corridor {args.length_m:g} m, {args.duration_s:g} s, seed {args.seed}: on-ramp "
          f"merge at x = {layout.merge:g} m, off-ramp at x = {layout.diverge:g} m; demand "
          f"{args.demand} veh/h/lane + ramp {args.ramp_demand} veh/h, ~{expected:.0f} vehicles")
    if args.fcd:
        name, steps, rows, most, vehicles = run_sumo(args.out, args.fcd == "gz")
        written.append(name)
        print(f"sumo: {vehicles['loaded']} vehicles loaded, {vehicles['inserted']} inserted, "
              f"{vehicles['running']} still running at the end, {vehicles['waiting']} waiting "
              f"to enter; FCD {steps} steps, {rows} vehicle rows, "
              f"{rows / max(steps, 1):.1f} vehicles per step on average, at most {most}")
    for name in written:
        path = os.path.join(args.out, name)
        print(f"wrote {path} ({os.path.getsize(path):,} bytes)")
    print(f"done in {time.monotonic() - started:.1f} s")


if __name__ == "__main__":
    main()
