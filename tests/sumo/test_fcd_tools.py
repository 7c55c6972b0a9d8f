"""scripts/sumo/fcd_tools.py on a small hand-written FCD (no SUMO needed): tiles are disjoint
time windows shifted along +x with prefixed ids and times from 0, sections hold exactly the
vehicles whose x is in them, and split pieces add up to the input; plain and gzip alike. The
scale measurements of docs/BENCHMARKS.md are only as good as these files."""
import gzip
import os
import re
import subprocess
import sys

SOURCE_DIR = os.environ.get("TRAJPRED_SOURCE_DIR",
                            os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
TOOL = os.path.join(SOURCE_DIR, "scripts", "sumo", "fcd_tools.py")
ROW = re.compile(r'<vehicle id="([^"]+)" x="([^"]+)"')
STEP = re.compile(r'<timestep time="([^"]+)"')


def write_fcd(path, steps=50, vehicles=3):
    """Vehicle v at x = 100 v + 2 i in step i (0.1 s apart), lane centre y = -1.6."""
    with open(path, "w") as f:
        f.write('<?xml version="1.0" encoding="UTF-8"?>\n<fcd-export>\n')
        for i in range(steps):
            f.write('    <timestep time="%.2f">\n' % (i / 10))
            for v in range(vehicles):
                f.write('        <vehicle id="v%d" x="%.2f" y="-1.60" angle="90.00" '
                        'type="DEFAULT_VEHTYPE" speed="20.00" pos="1.00" lane="main_0" '
                        'slope="0.00"/>\n' % (v, 100 * v + 2 * i))
            f.write('    </timestep>\n')
        f.write('</fcd-export>\n')


def read_fcd(path):
    """[(time, [(id, x)])] of a file fcd_tools wrote."""
    opener = gzip.open if path.endswith(".gz") else open
    steps = []
    with opener(path, "rt") as f:
        for line in f:
            m = STEP.search(line)
            if m:
                steps.append((float(m.group(1)), []))
                continue
            m = ROW.search(line)
            if m:
                steps[-1][1].append((m.group(1), float(m.group(2))))
    return steps


def run(*args):
    return subprocess.run([sys.executable, TOOL, *args], check=True, capture_output=True,
                          text=True, timeout=60).stdout


def test_tile_windows_shift_and_ids(tmp_path):
    src = str(tmp_path / "in.xml")
    write_fcd(src)
    out = str(tmp_path / "tiles.xml.gz")
    run("tile", src, "--out", out, "--start_s", "1", "--window_s", "1", "--tiles", "3",
        "--length_m", "300", "--gap_m", "1000")
    steps = read_fcd(out)
    assert [t for t, _ in steps] == [j / 10 for j in range(10)]
    for j, (_, rows) in enumerate(steps):
        assert len(rows) == 9
        for vid, x in rows:
            k, v = vid.split(".")
            k, v = int(k), int(v[1:])
            # Tile k holds input step 10 + 10 k + j (time 1 + k + j/10), moved by k * 1300 m.
            i = 10 + 10 * k + j
            assert abs(x - (100 * v + 2 * i + 1300 * k)) < 1e-6


def test_section_by_x(tmp_path):
    src = str(tmp_path / "in.xml")
    write_fcd(src)
    prefix = str(tmp_path / "s")
    run("section", src, "--out_prefix", prefix, "--cuts", "100,200", "--start_s", "1")
    sections = [read_fcd("%s%d.xml" % (prefix, s)) for s in range(3)]
    assert all(len(s) == 40 for s in sections)  # steps from 1.0 s, renumbered from 0
    assert sections[0][0][0] == 0.0
    total = 0
    for s, steps in enumerate(sections):
        lo, hi = [float("-inf"), 100, 200][s], [100, 200, float("inf")][s]
        for _, rows in steps:
            total += len(rows)
            assert all(lo <= x < hi for _, x in rows)
    assert total == 40 * 3


def test_split_pieces_add_up(tmp_path):
    src = str(tmp_path / "in.xml")
    write_fcd(src)
    prefix = str(tmp_path / "p")
    run("split", src, "--out_prefix", prefix, "--every_s", "2", "--gz")
    pieces = [read_fcd("%s%03d.xml.gz" % (prefix, k)) for k in range(3)]
    assert [len(p) for p in pieces] == [20, 20, 10]
    assert all(p[0][0] == 0.0 for p in pieces)
    assert sum(len(rows) for p in pieces for _, rows in p) == 150
    # The last piece's first step is input step 40: vehicle 0 at x = 80.
    assert pieces[2][0][1][0] == ("v0", 80.0)


def test_stats(tmp_path):
    src = str(tmp_path / "in.xml")
    write_fcd(src)
    out = run("stats", src)
    assert "timesteps 50, rows 150, vehicles per step mean 3.0 min 3 max 3" in out
