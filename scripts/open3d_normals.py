#!/usr/bin/env python3
"""Open3D's normal estimation, the whole process: read a PLY, estimate normals
with k nearest neighbours, orient them toward the scanner, write a binary PLY.

usage: open3d_normals.py IN.ply OUT.ply K OX,OY,OZ"""
import sys
import time
import open3d as o3d

t0 = time.time()
pcd = o3d.io.read_point_cloud(sys.argv[1])
t1 = time.time()
pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=int(sys.argv[3])))
pcd.orient_normals_towards_camera_location([float(v) for v in sys.argv[4].split(",")])
t2 = time.time()
o3d.io.write_point_cloud(sys.argv[2], pcd, write_ascii=False)
t3 = time.time()
print(f"open3d {len(pcd.points)} points: read {t1 - t0:.2f} s, normals {t2 - t1:.2f} s, write {t3 - t2:.2f} s",
      file=sys.stderr)
