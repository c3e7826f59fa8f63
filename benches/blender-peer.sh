#!/usr/bin/env bash
# Side by side: Blender's Lattice modifier against `crusher deform --backend cpu` on the same
# meshes (a 4x4x4 lattice with every CV moved, the same basis on both sides), in one run on
# this machine, with crusher's Bezier kernel on the same mesh beside it.
#   benches/blender-peer.sh [--basis bspline|catmull-rom|cardinal|linear|bezier] [REPEATS]
# Blender has no Bezier lattice: with --basis bezier its side keeps its default, B-spline.
# Needs Debian's `blender` (apt-get install blender). Prints medians and throughputs.
set -euo pipefail
cd "$(dirname "$0")/.."
basis=bspline
if [ "${1:-}" = "--basis" ]; then
    basis="${2:?--basis needs a name}"
    shift 2
fi
case "$basis" in
    bezier|bspline|catmull-rom|cardinal|linear) ;;
    *) echo "error: --basis $basis: one of bezier, bspline, catmull-rom, cardinal, linear" >&2; exit 2 ;;
esac
repeats="${1:-31}"
command -v blender >/dev/null || { echo "error: needs blender (apt-get install blender)" >&2; exit 2; }
cargo build --release --quiet
crusher=target/release/crusher
work=target/blender-peer
mkdir -p "$work"
lattice_file() { # BASIS FILE: the same CV moves for every basis
    python3 - "$1" "$2" <<'PY'
import json, math, sys
cvs = [{"translate": [0.3 * math.sin(i * 1.7), 0.25 * math.cos(i * 0.9), 0.35 * math.sin(i * 0.4)]} for i in range(64)]
spec = {"dims": [4, 4, 4], "cvs": cvs}
if sys.argv[1] != "bezier":
    spec["basis"] = sys.argv[1]
json.dump(spec, open(sys.argv[2], "w"))
PY
}
lattice_file "$basis" "$work/lattice-$basis.json"
lattice_file bezier "$work/lattice-bezier.json"
# The median of repeated deformations in one process (`--repeat`, after warm-up), in ms.
crusher_ms() { # MESH LATTICE [REPEATS]
    "$crusher" deform --backend cpu --repeat "${3:-$repeats}" --model "$1" --lattice "$2" \
        --out "$work/out.obj" 2>&1 | grep 'deformed' | sed -E 's/.* in ([0-9.]+) ms.*/\1/'
}
echo "basis: $basis (Blender: $( [ "$basis" = bezier ] && echo "bspline, its default; it has no Bezier lattice" || echo "$basis"))"
printf '%-10s %12s %15s %15s %15s %9s %9s\n' vertices "blender ms" "blender Mvtx/s" "crusher Mvtx/s" "bezier Mvtx/s" "vs blend" "vs bezier"
for n in 100000 1000000; do
    mesh="$work/ellipsoid-$n.obj"
    [ -f "$mesh" ] || "$crusher" -q generate --vertices "$n" --out "$mesh"
    blender_json=$(blender -b --factory-startup --python benches/blender/lattice_peer.py -- "$mesh" "$work/lattice-$basis.json" "$repeats" 2>/dev/null | grep '^{')
    # crusher's basis and its Bezier kernel interleaved, seven times each: the medians.
    basis_runs=() bezier_runs=()
    for _ in 1 2 3 4 5 6 7; do
        basis_runs+=("$(crusher_ms "$mesh" "$work/lattice-$basis.json")")
        bezier_runs+=("$(crusher_ms "$mesh" "$work/lattice-bezier.json")")
    done
    python3 - "$blender_json" "${basis_runs[*]}" "${bezier_runs[*]}" <<'PY'
import json, statistics, sys
b = json.loads(sys.argv[1])
crusher = statistics.median(float(x) for x in sys.argv[2].split())
bezier = statistics.median(float(x) for x in sys.argv[3].split())
modifier = max(b["modifier_paired"], 1e-9) * 1e3
n = b["vertices"]
on, off = b["with_modifier"] * 1e3, b["without_modifier"] * 1e3
print(f"{n:<10} {modifier:12.2f} {n / modifier / 1e3:15.1f} {n / crusher / 1e3:15.1f} {n / bezier / 1e3:15.1f} {modifier / crusher:8.1f}x {bezier / crusher:8.2f}x"
      f"   (crusher {crusher:.2f} ms, bezier {bezier:.2f} ms, medians of 7 runs of --repeat; Blender {b['blender']} {b['interpolation']}: update {on:.2f} ms on, {off:.2f} ms off)")
PY
done
