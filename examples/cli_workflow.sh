#!/usr/bin/env bash
# The command-line workflow on a folder of recordings: fit, predict, segment, stream,
# inspect and report. Uses `primitives` from PATH and $PYTHON (default python) to write the
# recordings.
#
#     bash examples/cli_workflow.sh [FOLDER]
set -euo pipefail
PYTHON=${PYTHON:-python}
work=${1:-$(mktemp -d)}
mkdir -p "$work/recordings"

# 3 repetitions of 24 chess moves (up to two squares, and the knight) as CSV files named by their move: right-1_00.csv, ...
"$PYTHON" - "$work/recordings" <<'PY'
import sys
import numpy as np
import primitives as pm

X, y = pm.datasets.chess_moves(max_squares=2)
seen = {}
for x, label in zip(X, y):
    k = seen[label] = seen.get(label, -1) + 1
    np.savetxt(f"{sys.argv[1]}/{label}_{k:02d}.csv", x, delimiter=",", header="x,y", comments="", fmt="%.3f")
PY

primitives fit "$work/recordings" -o "$work/chess.prim" --labels stem
primitives predict "$work/chess.prim" "$work"/recordings/knight-*_02.csv --format csv
primitives segment "$work/chess.prim" "$work/recordings/knight-up-right_00.csv"
# a stream of two moves, one frame a line on standard input; events as they are decided
{ cat "$work/recordings/right-1_00.csv"; tail -n +2 "$work/recordings/up-2_01.csv"; } \
  | primitives stream "$work/chess.prim" - | grep action
primitives inspect "$work/chess.prim" --max 3
primitives report "$work/chess.prim" "$work"/recordings/*_02.csv --labels stem --out "$work/report"
ls "$work/report"
