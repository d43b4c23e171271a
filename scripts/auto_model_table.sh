#!/usr/bin/env bash
# The README's --model auto table: three scenes, the default model and auto, from the CLI.
# Usage: bash scripts/auto_model_table.sh [OUT_DIR]   (ALBEDO=path/to/albedo to pick a build)
A=${ALBEDO:-albedo}; EX=$(cd "$(dirname "$0")/.." && pwd)/examples/scenes
OUT=${1:-auto-model-table}; mkdir -p "$OUT"; cd "$OUT"
for s in statue pairs sculpture; do
  if [ $s = sculpture ]; then $A simulate --preset sculpture $s.ply >/dev/null 2>&1; else $A simulate $EX/$s.toml $s.ply >/dev/null 2>&1; fi
  for m in blinn-phong auto; do
    $A reflectance $s.ply t_${s}_$m.ply --calibration $s.true_calibration.toml --model $m >/dev/null 2>&1
    r=$($A segment t_${s}_$m.ply t.ply --method region --no-merge --truth label --positive 3 --json 2>/dev/null | python3 -c "import json,sys; v=json.load(sys.stdin); print('%d %.3f'%(v['segments'],v['best_segment']['iou']))")
    g=$($A segment t_${s}_$m.ply t.ply --method region --truth label --positive 3 --json 2>/dev/null | python3 -c "import json,sys; v=json.load(sys.stdin); print('%d %.3f'%(v['segments'],v['best_segment']['iou']))")
    a=$($A roc t_${s}_$m.ply --score kd --truth label --positive 3 --json 2>/dev/null | python3 -c "import json,sys; print('%.4f'%json.load(sys.stdin)['auc'])")
    echo "$s $m | region $r | merge $g | kd AUC $a"
  done
done
