#!/usr/bin/env python3
"""A developed state of the benchmark scene chute-N (shared/bench/chute.md) as a LAMMPS/LIGGGHTS
data file (atom_style sphere / granular: id type diameter density x y z; velocities with the
angular velocity), from the last block of a dem `.data` file (MercuryDPM's format: a header
`N t xmin ymin zmin xmax ymax zmax`, then `x y z vx vy vz r ox oy oz wx wy wz species` a line).
Species 0 (flowing) becomes type 1, species 1 (the fixed base) type 2. The spring histories of the
open contacts are not carried over: the peers start with fresh springs.

    dem bench chute-8000 --cache DIR      # develops the flow and leaves DIR/chute-8000-*.data
    python3 make_chute_data.py DIR/chute-8000-*.data > chute-8000.data
"""
import sys

lines = open(sys.argv[1]).read().split("\n")
start = 0
i = 0
while i < len(lines) and lines[i].strip():  # find the last block's header
    n = int(lines[i].split()[0])
    start = i
    i += n + 1
header = lines[start].split()
n = int(header[0])
xmin, ymin, zmin, xmax, ymax, zmax = map(float, header[2:8])
rows = [l.split() for l in lines[start + 1 : start + 1 + n]]
ztop = max(float(r[2]) + float(r[6]) for r in rows)
print(f"chute-N from {sys.argv[1]} at t = {header[1]}\n")
print(f"{n} atoms\n2 atom types\n")
print(f"{xmin} {xmax} xlo xhi\n{ymin} {ymax} ylo yhi\n0 {max(zmax, 1.5 * ztop)} zlo zhi\n")
print("Atoms # sphere\n")
for k, r in enumerate(rows):
    print(f"{k + 1} {int(r[13]) + 1} {2 * float(r[6])!r} 2500 {r[0]} {r[1]} {r[2]}")
print("\nVelocities\n")
for k, r in enumerate(rows):
    print(f"{k + 1} {r[3]} {r[4]} {r[5]} {r[10]} {r[11]} {r[12]}")
