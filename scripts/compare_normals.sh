#!/usr/bin/env bash
# Side-by-side normal estimation: albedo vs Open3D (pip open3d) vs PCL
# (Debian pcl-tools), whole process (read a binary PLY, estimate normals with
# the same k, orient toward the scanner, write a binary file), on synthetic
# room scans of the given sizes. Prints wall time and peak memory.
#
#   pip install open3d numpy && apt-get install pcl-tools
#   scripts/compare_normals.sh [POINTS...]      (default: 1000000 10000000)
#
# REPS=N repeats each albedo/Open3D pair N times, alternating (timings on a
# shared 2-core machine vary by 10 % from run to run); NO_PCL=1 skips PCL.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(dirname "$here")
cargo build --release -q -p albedo-cli --manifest-path "$repo/Cargo.toml"
albedo="$repo/target/release/albedo"
work=${WORK:-$(mktemp -d)}
mkdir -p "$work"
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(1000000 10000000)
measure() { # label command...
  local label=$1; shift
  local out
  # Every tool writes a new file: replacing a large one costs the kernel
  # (freeing its pages, ext4's flush on replace) up to a second here, on
  # whichever tool happens to run after a previous write.
  rm -f "$work"/albedo_out.ply "$work"/o3d_out.ply "$work"/pcl_out.pcd
  sync
  out=$( { /usr/bin/time -f "%e %M" "$@" > /dev/null 2> "$work/stderr.txt"; } 2>&1 | tail -1 ) || true
  out=$(tail -1 "$work/stderr.txt")
  printf '%-28s %8s s %10s MiB\n' "$label" "$(echo "$out" | cut -d' ' -f1)" "$(( $(echo "$out" | cut -d' ' -f2) / 1024 ))"
}
for n in "${sizes[@]}"; do
  ply="$work/room_$n.ply"
  [ -f "$ply" ] || python3 "$here/room_scan.py" "$n" "$ply"
  echo "== $n points ($(nproc) cores)"
  for k in 16 30; do
    for _ in $(seq "${REPS:-1}"); do
      measure "albedo k=$k" "$albedo" normals "$ply" "$work/albedo_out.ply" --k "$k"
      measure "open3d k=$k" python3 "$here/open3d_normals.py" "$ply" "$work/o3d_out.ply" "$k" 0,0,1.5
    done
    if [ -z "${NO_PCL:-}" ] && command -v pcl_normal_estimation > /dev/null; then
      [ -f "$work/room_$n.pcd" ] || pcl_ply2pcd -format 1 "$ply" "$work/room_$n.pcd" > /dev/null
      measure "pcl k=$k (pcd in/out)" pcl_normal_estimation "$work/room_$n.pcd" "$work/pcl_out.pcd" -k "$k"
    fi
  done
done
