#!/usr/bin/env bash
# Side by side: PyGeM's FFD against the crusher Python package, in one run on this machine.
#   benches/pygem-peer.sh PYGEM_CHECKOUT [REPEATS]
# PYGEM_CHECKOUT: a checkout of github.com/mathLab/PyGeM (its pygem/ folder is imported from
# there; the PyPI package named pygem is an unrelated project). Builds crusher's package with
# `pip install ./python` (release) into target/pygem-peer-venv with numpy and scipy.
set -euo pipefail
cd "$(dirname "$0")/.."
pygem="${1:?usage: benches/pygem-peer.sh PYGEM_CHECKOUT [REPEATS]}"
[ -f "$pygem/pygem/ffd.py" ] || { echo "error: $pygem has no pygem/ffd.py" >&2; exit 2; }
venv=target/pygem-peer-venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check numpy scipy matplotlib
"$venv/bin/pip" install --quiet --disable-pip-version-check ./python
PYTHONPATH="$(cd "$pygem" && pwd)" "$venv/bin/python" benches/pygem_peer.py "${2:-5}"
