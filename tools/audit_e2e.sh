#!/usr/bin/env bash
# The end-to-end audit experiment of issue 32: two robots, one of them written in a foreign
# convention (tools/write_foreign.py: inverted gripper, intrinsic ZYX Euler deltas in degrees,
# tool frame, 10 Hz, no joints), pooled three ways and diagnosed:
#   xdemo  both robots as xdemo recorded them;
#   naive  the foreign data taken at face value, as if it were in the common convention
#          (its naive_card.json: xdemo's conventions, keys pointed at its fields, no timestamps);
#   card   xembody audit --card, the five conventions the data cannot tell stated by hand
#          (xembody card set), then xembody ingest --card.
# Every long step runs under nice -n 10, one at a time. Usage: tools/audit_e2e.sh [WORKDIR]
set -euo pipefail
W=${1:-out/e2e}
X=${XEMBODY:-.venv/bin/xembody}
PY=${PYTHON:-.venv/bin/python}
FOREIGN=ur5e
KEEP=panda

if [ ! -d "$W/raw/$KEEP" ]; then
  nice -n 10 $X collect --task Lift --robots $KEEP,$FOREIGN --episodes 150 --sessions 10 \
    --workers 1 --raw "$W/raw" --seed 0 --image-size 0
fi
nice -n 10 $PY tools/write_foreign.py --raw "$W/raw" --robot $FOREIGN --task Lift --out "$W/foreign"
nice -n 10 $X audit "$W/foreign/episodes.h5" --json "$W/audit.json" --card "$W/audit_card.json"
cp "$W/audit_card.json" "$W/card.json"
# what the data cannot tell (no joints): the frames are the robot's own, state column 7 is the
# finger gap in metres (0 = closed), so the action's gripper, which the audit finds "moves
# against state column 7", is 1 = closed; and the object state to copy
$X card set "$W/card.json" conventions.state.base=identity \
  conventions.state.tcp=identity 'conventions.state.gripper.range=[0, 0.08]' \
  'conventions.state.gripper.polarity="open_high"' \
  'conventions.action.gripper.polarity="closed_high"' keys.object_state=object_state

for v in xdemo naive card; do
  rm -rf "$W/$v/raw"
  mkdir -p "$W/$v/raw"
  cp -r "$W/raw/$KEEP" "$W/$v/raw/"
done
cp -r "$W/raw/$FOREIGN" "$W/xdemo/raw/"
for v in naive card; do
  c="$W/foreign/naive_card.json"
  [ $v = card ] && c="$W/card.json"
  nice -n 10 $X ingest --card "$c" --input "$W/foreign/episodes.h5" --robot $FOREIGN \
    --task Lift --session 0 --episodes-per-session 15 --start canonical --raw "$W/$v/raw"
done
for v in xdemo naive card; do
  rm -rf "$W/$v/tfds"
  nice -n 10 $X build --raw "$W/$v/raw" --data-dir "$W/$v/tfds" --configs all,$KEEP,$FOREIGN
  nice -n 10 $X validate xdemo/all --data-dir "$W/$v/tfds" --json "$W/$v/validation.json" || true
done
for v in xdemo naive card; do
  nice -n 10 $X diagnose --task Lift --robots $KEEP,$FOREIGN --data-dir "$W/$v/tfds" \
    --out "$W/$v/results" --workers 1 --raw "$W/$v/raw"
done
