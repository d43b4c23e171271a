#!/usr/bin/env bash
# The README's merge-by-model table: six simulated scenes, the PCA plane's
# normals (--no-jet) and the default's (the jet at the point where a surface bends), true calibration, from the CLI. For each: the positives' (label 3)
# best single-segment IoU after region growing alone (--no-merge) and with the
# default merge by model,
# and the other labelled surfaces' best IoU after the merge (so that merging
# too much shows: a surface swallowed by its neighbour loses its IoU).
# Usage: bash scripts/merge_table.sh [OUT_DIR]   (ALBEDO=path/to/albedo to pick a build)
set -euo pipefail
A=${ALBEDO:-albedo}; EX=$(cd "$(dirname "$0")/.." && pwd)/examples/scenes
OUT=${1:-merge-table}; mkdir -p "$OUT"; cd "$OUT"
best() { # kd.ply label [flags...] -> "segments iou"
  local kd=$1 label=$2; shift 2
  $A segment "$kd" seg.ply --method region "$@" --truth label --positive "$label" --json 2>/dev/null |
    python3 -c "import json,sys; v=json.load(sys.stdin); print('%d %.3f' % (v['segments'], v['best_segment']['iou']))"
}
echo "| scene | normals | region: segments, bronze IoU | merged: segments, bronze IoU | merged: other surfaces' IoU |"
echo "|---|---|---|---|---|"
for s in statue statue_far statue_near pairs sculpture urn bust figure; do
  if [ $s = sculpture ]; then $A simulate --preset sculpture $s.ply >/dev/null 2>&1; else $A simulate "$EX/$s.toml" $s.ply >/dev/null 2>&1; fi
  labels=$(python3 -c "
import re,sys
t=open('$EX/$s.toml').read() if '$s'!='sculpture' else ''
ids=sorted(set(int(x) for x in re.findall(r'^label = (\d+)', t, re.M))) if t else [1,2,4,5,6,7]
print(' '.join(str(i) for i in ids if i!=3))")
  for normals in no-jet default; do
    flag=(); [ $normals = no-jet ] && flag=(--no-jet)
    $A reflectance $s.ply kd.ply "${flag[@]}" --calibration $s.true_calibration.toml >/dev/null 2>&1
    region=$(best kd.ply 3 --no-merge); merged=$(best kd.ply 3)
    others=""
    for l in $labels; do others="$others L$l $(best kd.ply $l | cut -d' ' -f2)"; done
    echo "| $s | $normals | ${region/ /, } | ${merged/ /, } |$others |"
  done
done
