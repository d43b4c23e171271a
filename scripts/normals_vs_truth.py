#!/usr/bin/env python3
"""Normal error against a simulated scene's true normals, per label: what
`albedo simulate` writes (nx_true ny_true nz_true label) read back after
`albedo normals`. Prints median / 75th / 90th percentile error in degrees.

usage: normals_vs_truth.py NORMALS.ply [MORE.ply ...]   (needs the albedo Python package)"""
import sys
import numpy as np
import albedo

for path in sys.argv[1:]:
    c = albedo.read(path)
    dot = np.abs(c["nx"] * c["nx_true"] + c["ny"] * c["ny_true"] + c["nz"] * c["nz_true"])
    err = np.degrees(np.arccos(np.clip(dot, 0.0, 1.0)))
    label = c["label"].astype(int)
    cells = []
    for lab in np.unique(label):
        e = err[(label == lab) & np.isfinite(err)]
        if len(e):
            cells.append(f"{lab}: {np.median(e):.2f}/{np.percentile(e, 75):.2f}/{np.percentile(e, 90):.2f}")
    print(f"{path}: median/p75/p90 degrees by label  " + "  ".join(cells))
