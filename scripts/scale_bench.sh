#!/usr/bin/env bash
# How the reflectance stage scales with the size of a survey: synthetic room
# scans (scripts/room_scan.py) of 1M, 10M and 100M points, converted to LAZ,
# mapped with `albedo reflectance --k-normals 16` in memory (up to 10M) and
# out of core with `--max-memory 2GiB` (10M and 100M; the 100M scan would
# need ~20 GB in memory). Prints wall time, peak RSS, points/s and peak
# bytes per point for each run.
#
#   scripts/scale_bench.sh [POINTS...]     (default: 1000000 10000000 100000000)
#
# PYTHON names a Python with numpy (default python3). WORK=DIR keeps the generated scans between runs (the 100M one takes a few
# minutes to generate and 1.4 GB of disk as LAZ, 1.6 GB more as PLY while
# it is converted).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(dirname "$here")
cargo build --release -q -p albedo-cli --manifest-path "$repo/Cargo.toml"
albedo="$repo/target/release/albedo"
work=${WORK:-$(mktemp -d)}
mkdir -p "$work"
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(1000000 10000000 100000000)
run() { # points label args...
  local n=$1 label=$2; shift 2
  rm -f "$work/out.laz"
  /usr/bin/time -f "%e %M" "$albedo" reflectance "$@" > /dev/null 2> "$work/stderr.txt" || {
    cat "$work/stderr.txt"; exit 1; }
  read -r wall kib < <(tail -1 "$work/stderr.txt")
  awk -v n="$n" -v l="$label" -v w="$wall" -v k="$kib" 'BEGIN {
    printf "%11d  %-22s %8.1f s %8d MiB %10.0f points/s %6.0f bytes/point\n",
      n, l, w, k / 1024, n / w, k * 1024 / n }'
}
printf '%11s  %-22s %10s %12s %17s %18s\n' points run wall "peak RSS" speed memory
for n in "${sizes[@]}"; do
  laz="$work/room_$n.laz"
  if [ ! -f "$laz" ]; then
    "${PYTHON:-python3}" "$here/room_scan.py" "$n" "$work/room.ply"
    "$albedo" convert "$work/room.ply" "$laz" --origin 0,0,1.5 > /dev/null 2>&1
    rm -f "$work/room.ply"
  fi
  if [ "$n" -le 10000000 ]; then
    run "$n" "in memory" "$laz" "$work/out.laz" --k-normals 16
  fi
  if [ "$n" -ge 10000000 ]; then
    run "$n" "--max-memory 2GiB" "$laz" "$work/out.laz" --k-normals 16 --max-memory 2GiB
  fi
done
rm -f "$work/out.laz"
