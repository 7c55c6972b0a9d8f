"""Simulated corridors: scripts/sumo/make_scenario.py gives byte-identical files for a seed and
keeps its coordinate contract, and scripts/sumo/bridge.py streams a small corridor into a real
trajpred-server with every frame answered and every prediction scored against where SUMO's
vehicles really went; and its FCD, read by `trajpred dataset --sumo_fcd`, gives the pieces
an independent reading of the same XML expects, and replays through the server frame for frame."""
import gzip
import importlib.util
import json
import math
import os
import re
import shutil
import subprocess
import sys
from collections import defaultdict
from xml.etree import ElementTree

import pytest

SOURCE_DIR = os.environ.get("TRAJPRED_SOURCE_DIR",
                            os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
SCRIPTS = os.path.join(SOURCE_DIR, "scripts", "sumo")
sys.path.insert(0, os.path.join(SOURCE_DIR, "tests", "harness"))
from child_server import trajpred_server  # noqa: E402

MODELS = os.path.join(SOURCE_DIR, "models")
SUMO_TOOLS = os.path.join(os.environ.get("SUMO_HOME", "/usr/share/sumo"), "tools")
LANE_WIDTH_M = 3.2
FOOT_M = 0.3048

if not (shutil.which("sumo") and shutil.which("netconvert")
        and (os.path.isdir(os.path.join(SUMO_TOOLS, "traci"))
             or importlib.util.find_spec("traci"))):
    pytest.skip("SUMO is not installed (Debian: apt-get install sumo sumo-tools)",
                allow_module_level=True)


def required_env(name):
    value = os.environ.get(name)
    if not value:
        pytest.fail(f"{name} is not set (ctest sets it: run these tests with ctest -R sumo)")
    return value


def make_scenario(out, seed, *flags):
    subprocess.run([sys.executable, os.path.join(SCRIPTS, "make_scenario.py"), "--out",
                    str(out), "--seed", str(seed), "--preset", "small", *flags],
                   check=True, capture_output=True, text=True, timeout=120)
    return out


def bridge(*flags):
    return subprocess.run([sys.executable, os.path.join(SCRIPTS, "bridge.py"), *flags],
                          capture_output=True, text=True, timeout=200)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """The shipped default models, as scripts/run.sh serves them."""
    s = trajpred_server(
        required_env("TRAJPRED_SERVER"), str(tmp_path_factory.mktemp("server")),
        f"--model=vanilla_lstm={MODELS}/vanilla_lstm_us101.safetensors,"
        f"cnn_lstm={MODELS}/cnn_lstm_improved_us101.safetensors")
    yield s
    assert s.stop() == 0, s.log()


def test_the_same_seed_gives_the_same_files(tmp_path):
    a = make_scenario(tmp_path / "a", 3, "--duration_s", "30", "--fcd")
    b = make_scenario(tmp_path / "b", 3, "--duration_s", "30", "--fcd")
    c = make_scenario(tmp_path / "c", 4, "--duration_s", "30", "--fcd")
    z = make_scenario(tmp_path / "z", 3, "--duration_s", "30", "--fcd", "gz")
    for name in ("corridor.net.xml", "corridor.rou.xml", "scenario.sumocfg", "fcd.xml"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert (a / "fcd.xml").read_bytes() != (c / "fcd.xml").read_bytes()
    assert gzip.decompress((z / "fcd.xml.gz").read_bytes()) == (a / "fcd.xml").read_bytes()
    assert b"generated on" not in (a / "fcd.xml").read_bytes()[:4096]


def test_the_us101_preset_is_deterministic_per_seed(tmp_path):
    """Its driver types are drawn by the script from --seed, SUMO's draws by SUMO from it."""
    def us101(name, seed):
        out = tmp_path / name
        subprocess.run([sys.executable, os.path.join(SCRIPTS, "make_scenario.py"), "--out",
                        str(out), "--seed", str(seed), "--preset", "us101", "--duration_s", "20",
                        "--fcd"], check=True, capture_output=True, text=True, timeout=120)
        return out
    a, b, c = us101("a", 3), us101("b", 3), us101("c", 4)
    for name in ("corridor.net.xml", "corridor.rou.xml", "scenario.sumocfg", "fcd.xml"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert (a / "corridor.rou.xml").read_bytes() != (c / "corridor.rou.xml").read_bytes()
    assert (a / "fcd.xml").read_bytes() != (c / "fcd.xml").read_bytes()
    routes = ElementTree.parse(a / "corridor.rou.xml").getroot()
    taus = {t.get("tau") for t in routes.iter("vType")}
    assert len(taus) == 24, "each driver type its own reaction time"
    # The bottleneck: the road after the off-ramp is slower; the sublane model is on.
    net = ElementTree.parse(a / "corridor.net.xml").getroot()
    speed = {e.get("id"): float(e.find("lane").get("speed")) for e in net.iter("edge")
             if e.get("function") != "internal"}
    assert speed["main_out"] < speed["main_mid"]
    config = (a / "scenario.sumocfg").read_text()
    assert "lateral-resolution" in config and "lanechange.duration" not in config


def test_a_lane_drop_keeps_the_coordinate_contract(tmp_path):
    # make_scenario.py checks the contract on the net it writes; the dropped lane is the right one.
    out = make_scenario(tmp_path / "d", 1, "--drop_lanes", "1")
    net = ElementTree.parse(out / "corridor.net.xml").getroot()
    lanes = {e.get("id"): len(e.findall("lane")) for e in net.iter("edge")}
    assert lanes["main_out"] == 4 and lanes["main_mid"] == 5


def test_a_relative_out_directory_works(tmp_path):
    # netconvert and sumo run inside the scenario directory: a relative --out once broke them.
    subprocess.run([sys.executable, os.path.join(SCRIPTS, "make_scenario.py"), "--out", "rel",
                    "--preset", "small", "--duration_s", "10", "--fcd"],
                   cwd=tmp_path, check=True, capture_output=True, text=True, timeout=120)
    assert (tmp_path / "rel" / "corridor.net.xml").exists()
    assert (tmp_path / "rel" / "fcd.xml").stat().st_size > 0


def test_fcd_keeps_the_coordinate_contract(tmp_path):
    out = make_scenario(tmp_path / "s", 5, "--duration_s", "60", "--fcd")
    length = json.loads((out / "scenario.json").read_text())["length_m"]
    vehicle = re.compile(r'<vehicle id="([^"]+)" x="([^"]+)" y="([^"]+)".* lane="([^"]+)"')
    tracks = defaultdict(list)
    step = -1
    for line in open(out / "fcd.xml"):
        if "<timestep" in line:
            step += 1
        elif (m := vehicle.search(line)):
            v, x, y, lane = m.group(1), float(m.group(2)), float(m.group(3)), m.group(4)
            tracks[v].append((step, x, y, lane))
    assert len(tracks) > 50
    mainline = re.compile(r"^(main_\w+|:(merge_1|aux_end|decel_start|diverge_1)_\d+)_(\d+)$")
    lanes_seen, changes, biggest_step = set(), 0, 0.0
    for points in tracks.values():
        for (s0, x0, y0, l0), (s1, x1, y1, l1) in zip(points, points[1:]):
            if not (mainline.match(l0) and mainline.match(l1)) or s1 != s0 + 1:
                continue
            assert 0 <= x0 <= length and -6 * LANE_WIDTH_M <= y0 <= 0, (l0, x0, y0)
            lanes_seen.add(1 + math.floor(-y0 / LANE_WIDTH_M))
            biggest_step = max(biggest_step, abs(y1 - y0))
            changes += l0 != l1 and l0.rsplit("_", 1)[0] == l1.rsplit("_", 1)[0]
    # Lanes 1-5 and the auxiliary lane 6 all carry traffic; a lane change moves the vehicle
    # 3.2 m over --lanechange.duration (3 s), never in one jump.
    assert lanes_seen == {1, 2, 3, 4, 5, 6}
    assert changes > 10
    assert biggest_step < 0.15


def test_bridge_answers_every_frame_and_scores_the_predictions(server, tmp_path):
    scenario = make_scenario(tmp_path / "small", 7, "--duration_s", "60")
    summary_path = tmp_path / "summary.json"
    run = bridge("--scenario", str(scenario), "--target", server.target, "--seconds", "60",
                 "--model", "cnn_lstm", "--fallback_model", "constant_velocity",
                 "--wire", "packed", "--summary", str(summary_path), "--progress_s", "1")
    assert run.returncode == 0, run.stderr
    summary = json.loads(summary_path.read_text())
    assert json.loads(run.stdout) == summary
    assert "RMSE m 1s" in run.stderr
    assert summary["frames_sent"] == summary["frames_answered"] == 600
    assert summary["frames_skipped"] == summary["frame_errors"] == 0
    assert summary["vehicles_per_frame"] > 30
    assert summary["predictions"]["model"] > 1000 and summary["predictions"]["fallback"] > 1000
    for kind in ("model", "fallback"):
        by_horizon = summary["rmse_by_horizon_s"][kind]
        rmse = [by_horizon[f"{h:.1f}"]["rmse_m"] for h in (1, 2, 3, 4, 5)]
        assert all(r is not None and math.isfinite(r) for r in rmse), (kind, rmse)
        assert rmse == sorted(rmse) and rmse[0] < rmse[-1], (kind, rmse)
        # Predictions of the last 5 s cannot all be scored: fewer at each later horizon.
        seen = [by_horizon[h]["n"] + by_horizon[h]["left"] for h in sorted(by_horizon)]
        assert seen == sorted(seen, reverse=True) and seen[-1] > 0, (kind, seen)
    # Constant velocity is nearly exact over 1 s of a SUMO track: a bridge scoring against the
    # positions one step off (~3 m at 30 m/s) or with its axes swapped fails here.
    cv = summary["rmse_by_horizon_s"]["fallback"]
    assert cv["1.0"]["rmse_m"] < 0.6, cv["1.0"]
    assert abs(cv["1.0"]["mean_error_y_m"]) < 0.3 and abs(cv["1.0"]["mean_error_x_m"]) < 0.3
    # The corridor is 1.5 km long: vehicles leave before their later horizons.
    assert sum(summary["not_scored"]["left"].values()) > 0
    assert summary["not_scored"]["beyond_end"] > 0
    assert 0 < summary["frame_latency_ms"]["p50"] <= summary["frame_latency_ms"]["p99"]


def test_bridge_names_an_unreachable_server(tmp_path):
    scenario = make_scenario(tmp_path / "small", 7, "--duration_s", "10")
    run = bridge("--scenario", str(scenario), "--target", "127.0.0.1:1", "--seconds", "5",
                 "--connect_timeout", "2")
    assert run.returncode == 1
    assert "cannot reach the trajpred server at 127.0.0.1:1" in run.stderr
    assert run.stdout == ""


def read_fcd_independently(path):
    """The FCD as SUMO wrote it, read with the standard library: {sumo id: {frame: (lane, x, y)}}
    in feet with NGSIM's lane numbering, and the SUMO ids in order of first appearance."""
    tracks, order = {}, []
    for _, element in ElementTree.iterparse(path):
        if element.tag != "timestep":
            continue
        frame = round(float(element.get("time")) * 10)
        for v in element.iter("vehicle"):
            vid = v.get("id")
            if vid not in tracks:
                tracks[vid] = {}
                order.append(vid)
            lateral = -float(v.get("y"))
            tracks[vid][frame] = (1 + math.floor(lateral / LANE_WIDTH_M),
                                  lateral / FOOT_M, float(v.get("x")) / FOOT_M)
        element.clear()
    return tracks, order


def expected_pieces(tracks, lanes=range(1, 6)):
    """Every-vehicle pieces at stride 1, from docs/MODEL.md's definition alone: an ego at t from
    its 31st frame while 50 frames of future remain, in a lane of the set, whose eight
    neighbours (own lane: nearest ahead and behind by y; side lanes: the nearest by |dy| and that
    vehicle's own nearest ahead and behind; ties to the first-seen vehicle, i.e. the smaller
    number) all exist with 30 frames of history. Returns {sumo id: pieces}, candidates."""
    number = {vid: k + 1 for k, vid in enumerate(tracks)}
    by_frame = defaultdict(lambda: defaultdict(list))  # frame -> lane -> [(y, number, id)]
    for vid, rows in tracks.items():
        for f, (lane, _, y) in rows.items():
            by_frame[f][lane].append((y, number[vid], vid))

    def ahead(frame, lane, y):
        c = [r for r in by_frame[frame].get(lane, []) if r[0] > y]
        return min(c, key=lambda r: (r[0], r[1]))[2] if c else None

    def behind(frame, lane, y):
        c = [r for r in by_frame[frame].get(lane, []) if r[0] < y]
        return min(c, key=lambda r: (-r[0], r[1]))[2] if c else None

    def nearest(frame, lane, y):
        c = by_frame[frame].get(lane, [])
        return min(c, key=lambda r: (abs(r[0] - y), r[1])) if c else None

    def has(vid, first, last):
        rows = tracks[vid]
        return all(f in rows for f in range(first, last + 1))

    pieces, candidates = defaultdict(int), 0
    for vid, rows in tracks.items():
        first, last = min(rows), max(rows)
        for t in range(first + 30, last - 50 + 1):
            candidates += 1
            lane, _, y = rows[t]
            if lane not in lanes:
                continue
            slots = [ahead(t, lane, y), behind(t, lane, y)]
            for side in (lane - 1, lane + 1):
                n = nearest(t, side, y)
                slots += [n and n[2], n and ahead(t, side, n[0]), n and behind(t, side, n[0])]
            if all(s is not None and has(s, t - 30, t) for s in slots):
                pieces[vid] += 1
    return pieces, candidates


def test_fcd_becomes_the_pieces_an_independent_reading_expects_and_replays_answered(
        tmp_path, server):
    out = make_scenario(tmp_path / "s", 11, "--duration_s", "90", "--fcd")
    fcd = out / "fcd.xml"
    tracks, order = read_fcd_independently(str(fcd))
    assert len(tracks) > 50
    rows = sum(len(r) for r in tracks.values())

    cli = required_env("TRAJPRED_CLI")
    report_path = tmp_path / "report.json"
    run = subprocess.run([cli, "dataset", f"--sumo_fcd={fcd}", "--egos=all", "--stride=1",
                          "--lanes=1-5", f"--out={tmp_path / 'd.tpds'}",
                          f"--report={report_path}"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    report = json.loads(report_path.read_text())
    source = report["sources"][0]
    assert source["shape"] == "sumo-fcd"
    # Teleports would drop tracks; this corridor is small enough to have none.
    assert source["dropped_vehicles"] == [] and source["rejected_rows"] == 0, source["problems"]
    assert source["rows_accepted"] == rows
    assert report["funnel"]["vehicles"] == len(tracks)

    expected, candidates = expected_pieces(tracks)
    assert report["candidates"]["candidates"] == candidates
    got = {order[e["vehicle_id"] - 1]: e["pieces"] for e in source["egos"] if e["pieces"]}
    assert got == dict(expected)
    assert sum(expected.values()) == report["candidates"]["kept"] > 500

    # `trajpred merge` of the file alone evaluates exactly as the original, a speed band keeps
    # fewer pieces, and `trajpred dataset-stats` counts the band's pieces as merge kept them.
    evaluate = [cli, "evaluate", f"--weights={MODELS}/vanilla_lstm_us101.safetensors"]
    merge = [cli, "merge", f"--datasets={tmp_path / 'd.tpds'}"]
    subprocess.run(merge + [f"--out={tmp_path / 'm.tpds'}"], check=True, capture_output=True,
                   timeout=60)
    subprocess.run(merge + [f"--out={tmp_path / 'fast.tpds'}", "--speed=22-"], check=True,
                   capture_output=True, timeout=60)
    stats_path = tmp_path / "stats.json"
    subprocess.run([cli, "dataset-stats", f"--datasets={tmp_path / 'd.tpds'},"
                    f"{tmp_path / 'fast.tpds'}", f"--json={stats_path}"], check=True,
                   capture_output=True, timeout=60)
    stats = [d["subsets"]["all"] for d in json.loads(stats_path.read_text())["datasets"]]
    assert stats[0]["pieces"] == report["pieces"]
    fast = [b for b in stats[0]["speed_bands"] if b["band"] == "22-"]
    assert fast[0]["pieces"] == stats[1]["pieces"] == stats[1]["speed_bands"][2]["pieces"] > 0
    assert stats[1]["pieces"] < stats[0]["pieces"]
    assert stats[1]["speed_m_s"]["min"] >= 22
    tables = [subprocess.run(evaluate + [f"--dataset={tmp_path / name}"], capture_output=True,
                             text=True, timeout=120) for name in ("d.tpds", "m.tpds", "fast.tpds")]
    for t in tables:
        assert t.returncode == 0, t.stderr
    assert tables[1].stdout.replace("m.tpds", "d.tpds") == tables[0].stdout
    assert tables[2].stdout.replace("fast.tpds", "d.tpds") != tables[0].stdout

    replay = subprocess.run([required_env("TRAJPRED_CLIENT"), "replay",
                             f"--sumo_fcd={fcd}", f"--target={server.target}",
                             "--rate=lockstep"],
                            capture_output=True, text=True, timeout=180)
    assert replay.returncode == 0, replay.stderr
    frames = max(max(r) for r in tracks.values()) - min(min(r) for r in tracks.values()) + 1
    assert f"results {frames}, skipped by the server 0, frame errors 0" in replay.stdout, \
        replay.stdout
    model_row = re.search(r"^\| model \| (\d+) \|", replay.stdout, re.M)
    assert model_row and int(model_row.group(1)) > 0, replay.stdout
