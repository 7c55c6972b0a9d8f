#!/usr/bin/python3
"""Anchors for bench/ngsim_bench.cc: the same NGSIM CSVs read with Python's csv module (only the
8 columns the pipeline uses) and with numpy.loadtxt. Usage: ngsim_anchor.py FILE.csv..."""
import csv, sys, time, numpy as np
for path in sys.argv[1:]:
    t=time.process_time(); w=time.time(); n=0
    with open(path) as f:
        r=csv.reader(f); next(r)
        for row in r:
            v=(int(row[0]),int(row[1]),int(row[3]),float(row[4]),float(row[5]),int(row[13]),int(row[14]),int(row[15])); n+=1
    print(f"{path}: python csv {n} rows {time.time()-w:.2f} s wall {time.process_time()-t:.2f} s cpu -> {n/(time.process_time()-t)/1e6:.3f} M rows/s cpu")
    t=time.process_time(); w=time.time()
    a=np.loadtxt(path, delimiter=',', skiprows=1)
    print(f"{path}: numpy.loadtxt {a.shape[0]} rows {time.time()-w:.2f} s wall {time.process_time()-t:.2f} s cpu -> {a.shape[0]/(time.process_time()-t)/1e6:.3f} M rows/s cpu")
