#!/usr/bin/env python3
"""The strong-scaling model of dem under MPI (BENCHMARKS.md), for settle-10^6 and chute-10^6.

A rank of P owns N/P particles in its brick and keeps ghosts: the particles within
h = 2 r_max + skin of its faces, about one lattice layer (settle-N, a simple cubic lattice of
side N^(1/3)) or 1.1 particle diameters (chute-N, 40 dense layers over a periodic base). A step
costs the rank
    t = tau * (N/P) * (1 + beta * g)                      (its particles and its ghosts)
      + m * lat + w * 8 B * G / bw                        (the ghost update, m neighbours)
      + 2 * lat_ar * log2(P)                              (two all-reduces)
      + (P * lat + c_red * (N/P + G)) / R                 (a redistribution every R steps:
                                                           the all-to-all of counts, and
                                                           re-sorting the rank's particles)
with g = G / (N/P) the ghosts per owned particle and beta = 1, an upper bound: a ghost is not
integrated and two ghosts make no pair, but it is sorted into the neighbour grid, its pairs with
owned particles are computed on both ranks, it travels every step, and the ranks wait for each
other at its update. tau, the serial time per
particle-step, includes the serial run's own neighbour builds; c_red = 40 ns a particle is what a
redistribution costs beyond a build (settle-64000 on 2 ranks: 5.3 ms against 3.8 ms for the
build of its 35800 particles and ghosts). Bricks: cubes (settle) or columns (chute); P need not be a cube or a
square (the brick's side is then a mean). Speed-up S = tau N / t.

    python3 examples/peers/scaling_model.py [lat_us bw_GBps [N]]   (default: a cluster network, 10^6)
"""
import math
import sys

# measured on one thread of the 2-core VM (BENCHMARKS.md): ns per particle-step
TAU = {"settle": 8.6e-9, "chute": 97e-9}
# this machine's MPI (examples/mpi_pingpong.rs): 0.34 us, 23 GB/s; a cluster: 1.5 us, 10 GB/s
lat = float(sys.argv[1]) * 1e-6 if len(sys.argv) > 1 else 1.5e-6
bw = float(sys.argv[2]) * 1e9 if len(sys.argv) > 2 else 10e9
lat_ar = lat
R = 50  # steps between rebuilds
N = int(float(sys.argv[3])) if len(sys.argv) > 3 else 1_000_000


def ghosts(scene, p):
    """Ghosts per brick and neighbours, for P = p bricks."""
    if scene == "settle":
        side = N ** (1 / 3)  # lattice planes along each axis
        a = side / p ** (1 / 3)  # planes per brick side
        g = (a + 2) ** 3 - a ** 3  # one plane each side, edges and corners included
        return g, 26
    # chute: columns of 40 layers over an area of N/40 particle cross-sections
    side = math.sqrt(N / 40)  # particle diameters
    a = side / math.sqrt(p)
    h = 1.1
    g = 40 * ((a + 2 * h) ** 2 - a ** 2)
    return g, 8


def step(scene, p):
    g, m = ghosts(scene, p)
    own = N / p
    words = 6 if scene == "settle" else 9  # x, v (and omega with rotation)
    c_red = 40e-9
    t = TAU[scene] * own * (1 + g / own) + m * lat + words * 8 * g / bw
    t += 2 * lat_ar * math.log2(p) + (p * lat + c_red * (own + g)) / R
    return t, g / own


print(f"latency {lat * 1e6:.2f} us, bandwidth {bw / 1e9:.0f} GB/s; N = {N}")
print("| scene | P | particles/rank | ghosts/owned | step (ms) | speed-up | efficiency |")
print("|---|---|---|---|---|---|---|")
for scene in ["settle", "chute"]:
    serial = TAU[scene] * N
    for p in [2, 64, 256, 1024]:
        t, gf = step(scene, p)
        s = serial / t
        print(f"| {scene}-{N} | {p} | {N // p} | {gf:.2f} | {t * 1e3:.3f} | {s:.3g} | {s / p:.0%} |")
