#!/usr/bin/env bash
# The training-speed table of GUIDE.md ("Training speed"): omg's bench and the PyTorch replica
# (../shared/tools/torch-reference) run alternately, case by case, for ROUNDS rounds (default 2),
# so both see the same machine load. Needs the replica's venv (TORCH_PY, default
# ~/.cache/omg-torch/bin/python; see that folder's README). Prints the lines to read off:
# omg's "fused ... ms/step" and inference lines, the replica's "TORCH" lines.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
py=${TORCH_PY:-$HOME/.cache/omg-torch/bin/python}
replica=../shared/tools/torch-reference/replica.py
[[ -x $py ]] || { echo "error: no PyTorch venv at $py (see ../shared/tools/torch-reference/README.md)" >&2; exit 1; }
cargo bench --bench model --no-run -q 2>/dev/null
for round in $(seq "${ROUNDS:-2}"); do
  for threads in 2 1; do
    for b in 8 32; do
      echo "== round $round, $threads thread(s), train $b x 96"
      RAYON_NUM_THREADS=$threads cargo bench -q --bench model -- default "$b" fused 2>/dev/null \
        | grep -E "^(threads|default|  inference|inference)" | head -4
      OMG_CHECKOUT=. "$py" "$replica" train "$b" 96 5 "$threads" | sed 's/ all_steps=.*//'
    done
    OMG_CHECKOUT=. "$py" "$replica" infer 10 "$threads" | sed 's/ all=.*//'
  done
done
