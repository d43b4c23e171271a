#!/usr/bin/env bash
# Side-by-side region growing (issue 15): albedo vs PCL 1.13 RegionGrowing on
# the same synthetic room scan with normals, in one run, alternating.
#   albedo: `albedo segment kd.ply seg.ply --method region --no-merge`, whole
#           process (read, neighbour graph, growing, write), /usr/bin/time;
#           and with `--neighbours grid` (the scan's own row × column grid).
#           PCL grows regions only, so the default merge by reflectance model
#           is left out of the pairs and timed once on its own.
#   PCL:    RegionGrowing::extract alone (its kd-tree, k-nearest search and
#           growing; reading and PCL's normals not counted), on the same
#           points and normals as a binary PCD (scripts/pcl_region_growing.cpp).
#
#   apt-get install libpcl-dev && pip install numpy
#   scripts/compare_region_growing.sh [POINTS...]     (default: 2000000)
#
# Each albedo run writes a new file (the last output is removed first, then
# `sync`): replacing an existing 136 MB file costs ext4 0.04–0.09 s more
# (freeing the old file's blocks, and auto_da_alloc allocating the new
# one's at the rename), which is the file system's work and was charged
# to the grid run only (it replaced the k-nearest run's output).
#
# REPS=N alternating pairs (default 3); K=k of the albedo graph and of PCL
# (default 10, albedo's default; PCL's own default, 30, is run once too).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(dirname "$here")
cargo build --release -q -p albedo-cli --manifest-path "$repo/Cargo.toml"
albedo="$repo/target/release/albedo"
work=${WORK:-$(mktemp -d)}
mkdir -p "$work"
k=${K:-10}
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(2000000)
pcl="$work/pcl_region_growing"
if [ ! -x "$pcl" ]; then
  # shellcheck disable=SC2046
  g++ -O3 -march=native "$here/pcl_region_growing.cpp" -o "$pcl" \
    $(pkg-config --cflags --libs pcl_segmentation pcl_io pcl_search pcl_kdtree pcl_common)
fi
for n in "${sizes[@]}"; do
  room="$work/room_$n.ply" kd="$work/kd_$n.ply" pcd="$work/kd_$n.pcd"
  # With its scan grid (row, column), so `--neighbours grid` can be timed too.
  [ -f "$room" ] || python3 "$here/room_scan.py" "$n" "$room" --grid
  [ -f "$kd" ] || "$albedo" reflectance "$room" "$kd" --k-normals 16 2> /dev/null
  [ -f "$pcd" ] || "$albedo" convert "$kd" "$pcd" --encoding binary > /dev/null
  echo "== $n points ($(nproc) cores), k = $k"
  for _ in $(seq "${REPS:-3}"); do
    rm -f "$work/seg.ply"; sync
    /usr/bin/time -o "$work/time.txt" -f "%e %M" "$albedo" segment "$kd" "$work/seg.ply" --method region --no-merge --k "$k" > /dev/null 2>&1
    t=$(tail -1 "$work/time.txt")
    a=${t% *}
    printf 'albedo segment --method region --no-merge (whole process) %8s s %6s MiB\n' "$a" "$(( ${t#* } / 1024 ))"
    rm -f "$work/seg.ply"; sync
    /usr/bin/time -o "$work/time.txt" -f "%e %M" "$albedo" segment "$kd" "$work/seg.ply" --method region --no-merge --neighbours grid > /dev/null 2>&1
    t=$(tail -1 "$work/time.txt")
    g=${t% *}
    printf 'albedo segment --method region --no-merge --neighbours grid %6s s %6s MiB\n' "$g" "$(( ${t#* } / 1024 ))"
    p=$("$pcl" "$pcd" "$k" | sed 's/.*extract_s //')
    printf 'PCL RegionGrowing extract (k = %s)             %8s s   ratio %.2fx (grid %.2fx)\n' "$k" "$p" "$(echo "$p / $a" | bc -l)" "$(echo "$p / $g" | bc -l)"
  done
  rm -f "$work/seg.ply"; sync
  /usr/bin/time -o "$work/time.txt" -f "%e %M" "$albedo" segment "$kd" "$work/seg.ply" --method region --k "$k" > /dev/null 2>&1
  t=$(tail -1 "$work/time.txt")
  printf 'albedo segment --method region (default: grown, then merged by model) %s s %s MiB\n' "${t% *}" "$(( ${t#* } / 1024 ))"
  p30=$("$pcl" "$pcd" 30 | sed 's/.*extract_s //')
  printf 'PCL RegionGrowing extract (k = 30, its default) %7s s\n' "$p30"
done
