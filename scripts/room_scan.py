#!/usr/bin/env python3
"""Writes a synthetic terrestrial scan of a 20 x 12 x 4 m room with a pillar
(scanner at (0, 0, 1.5), 4 mm range noise) as a binary little-endian PLY with
float x y z and intensity: the input of scripts/compare_normals.sh.

usage: room_scan.py POINTS OUT.ply [--grid]

--grid adds uint row and column properties (the scanner's elevation and
azimuth steps), so albedo reads the scan as organized (`--neighbours grid`)."""
import sys
import numpy as np

def room_scan(n, seed=1):
    rows = max(1, int(round((n / 2) ** 0.5)))
    cols = -(-n // rows)
    el = -1.2 + 2.4 * (np.arange(rows) + 0.5) / rows
    az = 2 * np.pi * (np.arange(cols) + 0.5) / cols
    el, az = np.meshgrid(el, az, indexing="ij")
    el, az = el.ravel()[:n], az.ravel()[:n]
    d = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)
    o = np.array([0.0, 0.0, 1.5])
    lo, hi = np.array([-8.0, -5.0, 0.0]), np.array([12.0, 7.0, 4.0])
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(d > 0, hi, lo)
        t = np.where(np.abs(d) > 1e-12, (bound - o) / d, np.inf).min(axis=1)
        for axis, sign in [(0, -1), (0, 1), (1, -1), (1, 1)]:
            centre = (4.0, 2.0)
            plane = centre[axis] + sign * 0.5
            s = (plane - o[axis]) / d[:, axis]
            other = 1 - axis
            q = o[other] + s * d[:, other]
            hit = (s > 0) & (s < t) & (np.abs(q - centre[other]) <= 0.5)
            t = np.where(hit, s, t)
    t = t + np.random.default_rng(seed).normal(0, 0.004, n)
    return o + t[:, None] * d

def write_ply(path, xyz, grid=False):
    n = len(xyz)
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4")]
    if grid:
        fields += [("row", "<u4"), ("column", "<u4")]
    rec = np.zeros(n, dtype=fields)
    rec["x"], rec["y"], rec["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    rec["intensity"] = 0.5
    extra = ""
    if grid:
        # room_scan's rays run elevation-major: index = row * cols + column.
        cols = -(-n // max(1, int(round((n / 2) ** 0.5))))
        rec["row"], rec["column"] = np.arange(n) // cols, np.arange(n) % cols
        extra = "property uint row\nproperty uint column\n"
    with open(path, "wb") as f:
        f.write(("ply\nformat binary_little_endian 1.0\ncomment albedo_origin 0 0 1.5\n"
                 f"element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
                 f"property float intensity\n{extra}end_header\n").encode())
        f.write(rec.tobytes())

if __name__ == "__main__":
    write_ply(sys.argv[2], room_scan(int(sys.argv[1])), grid="--grid" in sys.argv[3:])
