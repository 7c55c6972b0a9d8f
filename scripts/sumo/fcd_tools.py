#!/usr/bin/python3
"""Reshapes SUMO floating car data (FCD) for the scale measurements of docs/BENCHMARKS.md.

    fcd_tools.py stats FCD
        vehicles per timestep (mean, min, max) and the x range, to pick windows and sections.

    fcd_tools.py tile FCD --out OUT --start_s T0 --window_s W --tiles N [--gap_m G]
        N time windows of one corridor's FCD laid end to end along +x as one long scenario:
        window k (input times T0 + k*W ... T0 + (k+1)*W) is shifted by k * (corridor length +
        G) in x and its vehicle ids get the prefix "k.", and every window starts at time 0.
        One SUMO run of a corridor that fills in a few minutes thus gives any number of
        vehicles per frame; SUMO itself would need the whole long corridor's fill time
        (its length at ~25 m/s) before it held them. The windows are disjoint in time, so no
        two tiles hold the same traffic. The gap (default 1000 m) is far beyond the
        neighbourhood a scene takes (±3 lanes, ±30 m), so the tiles are independent
        corridors that happen to share one frame: a traffic centre's several roads.

    fcd_tools.py section FCD --out_prefix P --cuts X1,X2,... [--start_s T0 --end_s T1] [--gz]
        one FCD file per longitudinal section [-inf, X1), [X1, X2), ..., [Xn, inf):
        P0.xml, P1.xml, ... (P0.xml.gz, ... with --gz), times from T0 renumbered from 0.
        A vehicle belongs to the section its front bumper is in at that step, so a vehicle
        crossing a cut leaves one file and enters the next; cut in a tiled scenario's gaps,
        no vehicle crosses.

    fcd_tools.py split FCD --out_prefix P --every_s S [--gz]
        consecutive pieces of S seconds: P000.xml, P001.xml, ..., each from time 0, ids kept
        (so that one long run can be replayed piece by piece, each piece its own replay).

Input and output are plain or gzip XML (by the name's .gz). The FCD must be SUMO's own
layout, one element per line (what `sumo --fcd-output` writes); that is what keeps this a
line filter fast enough for files of gigabytes, instead of a full XML parse.
"""

import argparse
import gzip
import os
import re
import sys
import tempfile

TIME = re.compile(r'<timestep time="([^"]+)"')
ID = re.compile(r' id="([^"]*)"')
X = re.compile(r' x="([^"]+)"')


def open_in(path):
    return gzip.open(path, "rt") if path.endswith(".gz") else open(path, "r")


def open_out(path):
    # Level 1: the FCD is read once or twice; a smaller file is not worth the minutes.
    return gzip.open(path, "wt", compresslevel=1) if path.endswith(".gz") else open(path, "w")


def steps(path):
    """Yields (time_s, [vehicle lines]) in file order."""
    t = None
    rows = []
    with open_in(path) as f:
        for line in f:
            s = line.strip()
            if s.startswith("<vehicle"):
                rows.append(s)
            elif s.startswith("<timestep"):
                m = TIME.search(s)
                t = float(m.group(1))
                rows = []
                if s.endswith("/>"):  # an empty step
                    yield t, rows
                    t = None
            elif s.startswith("</timestep"):
                yield t, rows
                t = None


HEADER = '<?xml version="1.0" encoding="UTF-8"?>\n<fcd-export>\n'
FOOTER = "</fcd-export>\n"


def write_step(out, t, rows):
    out.write('    <timestep time="%.2f">\n' % t)
    for r in rows:
        out.write("        ")
        out.write(r)
        out.write("\n")
    out.write("    </timestep>\n")


def cmd_stats(a):
    n = []
    xmin, xmax = float("inf"), float("-inf")
    for _, rows in steps(a.fcd):
        n.append(len(rows))
        for r in rows:
            x = float(X.search(r).group(1))
            xmin, xmax = min(xmin, x), max(xmax, x)
    print("timesteps %d, rows %d, vehicles per step mean %.1f min %d max %d, x %.1f .. %.1f m"
          % (len(n), sum(n), sum(n) / max(1, len(n)), min(n), max(n), xmin, xmax))
    if a.every_s:
        k = int(round(a.every_s * 10))
        for i in range(0, len(n), k):
            part = n[i:i + k]
            print("  t %7.1f s: mean %.1f" % (i / 10, sum(part) / len(part)))


def cmd_tile(a):
    length = a.length_m
    steps_per_window = int(round(a.window_s * 10))
    tmp = tempfile.mkdtemp(dir=os.path.dirname(os.path.abspath(a.out)))
    parts = [open(os.path.join(tmp, "tile%d" % k), "w") for k in range(a.tiles)]
    first = round(a.start_s * 10)
    for t, rows in steps(a.fcd):
        i = round(t * 10) - first
        if i < 0:
            continue
        k, j = divmod(i, steps_per_window)
        if k >= a.tiles:
            break
        dx = k * (length + a.gap_m)
        f = parts[k]
        for r in rows:
            x = float(X.search(r).group(1)) + dx
            r = X.sub(' x="%.2f"' % x, r, count=1)
            r = ID.sub(lambda m: ' id="%d.%s"' % (k, m.group(1)), r, count=1)
            f.write("%d\t%s\n" % (j, r))
    for f in parts:
        f.close()
    ins = [open(os.path.join(tmp, "tile%d" % k)) for k in range(a.tiles)]
    pending = [f.readline() for f in ins]
    total = 0
    with open_out(a.out) as out:
        out.write(HEADER)
        for j in range(steps_per_window):
            rows = []
            for k, f in enumerate(ins):
                while pending[k]:
                    step, row = pending[k].rstrip("\n").split("\t", 1)
                    if int(step) != j:
                        break
                    rows.append(row)
                    pending[k] = f.readline()
            total += len(rows)
            write_step(out, j / 10, rows)
        out.write(FOOTER)
    for k, f in enumerate(ins):
        f.close()
        os.remove(os.path.join(tmp, "tile%d" % k))
    os.rmdir(tmp)
    print("wrote %s: %d tiles of %.0f s from t = %.0f s, %d steps, %d rows, %.1f vehicles per step"
          % (a.out, a.tiles, a.window_s, a.start_s, steps_per_window, total,
             total / steps_per_window))


def cmd_section(a):
    cuts = [float(c) for c in a.cuts.split(",")]
    ext = ".xml.gz" if a.gz else ".xml"
    outs = [open_out("%s%d%s" % (a.out_prefix, s, ext)) for s in range(len(cuts) + 1)]
    counts = [0] * len(outs)
    nsteps = 0
    for o in outs:
        o.write(HEADER)
    for t, rows in steps(a.fcd):
        if t < a.start_s:
            continue
        if a.end_s is not None and t > a.end_s:
            break
        nsteps += 1
        by = [[] for _ in outs]
        for r in rows:
            x = float(X.search(r).group(1))
            s = sum(1 for c in cuts if x >= c)
            by[s].append(r)
        for s, o in enumerate(outs):
            counts[s] += len(by[s])
            write_step(o, t - a.start_s, by[s])
    for o in outs:
        o.write(FOOTER)
        o.close()
    for s, c in enumerate(counts):
        print("section %d: %s%d%s, %.1f vehicles per step" % (s, a.out_prefix, s, ext, c / nsteps))


def cmd_split(a):
    ext = ".xml.gz" if a.gz else ".xml"
    per = int(round(a.every_s * 10))
    out, piece, first, rows_in = None, -1, None, 0
    for t, rows in steps(a.fcd):
        i = round(t * 10)
        first = i if first is None else first
        k = (i - first) // per
        if k != piece:
            if out:
                out.write(FOOTER)
                out.close()
                print("%s%03d%s: %d rows" % (a.out_prefix, piece, ext, rows_in))
            piece, rows_in = k, 0
            out = open_out("%s%03d%s" % (a.out_prefix, k, ext))
            out.write(HEADER)
        write_step(out, (i - first - k * per) / 10, rows)
        rows_in += len(rows)
    if out:
        out.write(FOOTER)
        out.close()
        print("%s%03d%s: %d rows" % (a.out_prefix, piece, ext, rows_in))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("stats", help="vehicles per step and x range")
    s.add_argument("fcd")
    s.add_argument("--every_s", type=float, default=0, help="also the mean per this many seconds")
    t = sub.add_parser("tile", help="time windows of one corridor laid end to end along +x")
    t.add_argument("fcd")
    t.add_argument("--out", required=True)
    t.add_argument("--start_s", type=float, required=True)
    t.add_argument("--window_s", type=float, required=True)
    t.add_argument("--tiles", type=int, required=True)
    t.add_argument("--length_m", type=float, required=True, help="the corridor's length")
    t.add_argument("--gap_m", type=float, default=1000)
    c = sub.add_parser("section", help="one FCD file per longitudinal section")
    c.add_argument("fcd")
    c.add_argument("--out_prefix", required=True)
    c.add_argument("--cuts", required=True, help="x (m) of the cuts, ascending")
    c.add_argument("--start_s", type=float, default=0)
    c.add_argument("--end_s", type=float, default=None)
    c.add_argument("--gz", action="store_true")
    x = sub.add_parser("split", help="consecutive pieces of a fixed duration")
    x.add_argument("fcd")
    x.add_argument("--out_prefix", required=True)
    x.add_argument("--every_s", type=float, required=True)
    x.add_argument("--gz", action="store_true")
    a = p.parse_args()
    {"stats": cmd_stats, "tile": cmd_tile, "section": cmd_section, "split": cmd_split}[a.cmd](a)


if __name__ == "__main__":
    sys.exit(main())
