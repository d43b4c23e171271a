#!/usr/bin/env bash
# The README's KITTI table: AUC of the self-calibrated k_d map against the
# smoothed-intensity control (K = 20) and raw intensity, on the five tasks,
# for each SemanticKITTI frame given (default: the shared seq00 frames).
#   scripts/kitti_auc.sh [FRAME.bin ...]        (ALBEDO=path/to/albedo; ALBEDO_FLAGS="--model auto" adds flags to reflectance)
set -euo pipefail
albedo=${ALBEDO:-target/release/albedo}
frames=("$@")
if [ ${#frames[@]} -eq 0 ]; then
  frames=(../shared/data/semantickitti_seq00/velodyne/000000.bin ../shared/data/semantickitti_seq00/velodyne/000001.bin)
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
tasks=("lane/road:--positive 60 --negative 40" "road/sidewalk:--positive 40 --negative 48"
  "vegetation/terrain:--positive 70 --negative 72" "car:--positive 10" "traffic sign:--positive 81")
auc() { python3 -c 'import json,sys; v=json.load(sys.stdin); c=v.get("control") or {}; print("%.3f %s" % (v["auc"], "%.3f" % c["auc"] if c else "-"))'; }
for f in "${frames[@]}"; do
  # shellcheck disable=SC2086
  "$albedo" reflectance "$f" "$tmp/kd.ply" --self-calibrate --grazing-limit 89.9 ${ALBEDO_FLAGS:-} > /dev/null 2> "$tmp/log" || { cat "$tmp/log"; exit 2; }
  echo "$(basename "$f"): AUC k_d / smoothed intensity / raw"
  gains=()
  for t in "${tasks[@]}"; do
    name=${t%%:*}; args=${t#*:}
    # shellcheck disable=SC2086
    read -r kd smooth < <("$albedo" roc "$tmp/kd.ply" --score kd --truth label $args --control smooth:20 --json | auc)
    # shellcheck disable=SC2086
    read -r raw _ < <("$albedo" roc "$tmp/kd.ply" --score intensity --truth label $args --json | auc)
    printf '  %-20s %s / %s / %s\n' "$name" "$kd" "$smooth" "$raw"
  done
done
