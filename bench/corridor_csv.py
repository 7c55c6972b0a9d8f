#!/usr/bin/env python3
"""Writes a synthetic motorway corridor as an NGSIM period CSV, for `trajpred-client replay
--sections` measurements: LANES lanes of PER_LANE vehicles SPACING ft apart, lane L at
3.6 + 0.2·L ft per frame (so that side-lane neighbours change), lanes staggered by 10 ft, frames
0 … FRAMES − 1 at 10 Hz. The shape of tests/client/sections_test.cc's corridor (5 × 1,000, 50 ft).

    bench/corridor_csv.py OUT.csv [--lanes 5] [--per_lane 1000] [--spacing 50] [--frames 75]
"""
import argparse


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out")
    p.add_argument("--lanes", type=int, default=5)
    p.add_argument("--per_lane", type=int, default=1000)
    p.add_argument("--spacing", type=float, default=50.0)
    p.add_argument("--frames", type=int, default=75)
    a = p.parse_args()
    with open(a.out, "w") as f:
        f.write("Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,Global_X,Global_Y,"
                "v_Length,v_Width,v_Class,v_Vel,v_Acc,Lane_ID,Preceeding,Following,Space_Hdwy,"
                "Time_Hdwy\n")
        for lane in range(1, a.lanes + 1):
            x = 12 * (lane - 0.5)
            speed = 3.6 + 0.2 * lane
            for k in range(a.per_lane):
                vid = (lane - 1) * a.per_lane + k + 1
                y0 = a.spacing * k + 10.0 * lane
                rows = []
                for fr in range(a.frames):
                    y = y0 + speed * fr
                    rows.append(f"{vid},{fr},{a.frames},{1118846980000 + 100 * fr},{x:.3f},{y:.3f},"
                                f"{6451000 + x:.3f},{1873000 + y:.3f},15,6,2,40,0,{lane},0,0,50,"
                                "1.25\n")
                f.write("".join(rows))


if __name__ == "__main__":
    main()
