#!/usr/bin/env bash
# Side by side: Blender's Lattice modifier against `crusher deform --backend cpu` on the same
# meshes (a 4x4x4 lattice with every CV moved), in one run on this machine.
#   benches/blender-peer.sh [REPEATS]
# Needs Debian's `blender` (apt-get install blender). Prints medians and throughputs.
set -euo pipefail
cd "$(dirname "$0")/.."
repeats="${1:-31}"
command -v blender >/dev/null || { echo "error: needs blender (apt-get install blender)" >&2; exit 2; }
cargo build --release --quiet
crusher=target/release/crusher
work=target/blender-peer
mkdir -p "$work"
python3 - "$work/lattice.json" <<'PY'
import json, math, sys
cvs = [{"translate": [0.3 * math.sin(i * 1.7), 0.25 * math.cos(i * 0.9), 0.35 * math.sin(i * 0.4)]} for i in range(64)]
json.dump({"dims": [4, 4, 4], "cvs": cvs}, open(sys.argv[1], "w"))
PY
printf '%-10s %14s %16s %16s %10s\n' vertices "blender ms" "blender Mvtx/s" "crusher Mvtx/s" ratio
for n in 100000 1000000; do
    mesh="$work/ellipsoid-$n.obj"
    [ -f "$mesh" ] || "$crusher" -q generate --vertices "$n" --out "$mesh"
    blender_json=$(blender -b --factory-startup --python benches/blender/lattice_peer.py -- "$mesh" "$work/lattice.json" "$repeats" 2>/dev/null | grep '^{')
    # Like Blender's repeated depsgraph updates: the median of repeated deformations in one
    # process (`--repeat`), and separately the one-shot time of a fresh process.
    line=$("$crusher" deform --backend cpu --repeat "$repeats" --model "$mesh" --lattice "$work/lattice.json" --out "$work/out.obj" 2>&1 | grep 'deformed')
    crusher_ms=("$(echo "$line" | sed -E 's/.* in ([0-9.]+) ms.*/\1/')")
    line=$("$crusher" deform --backend cpu --model "$mesh" --lattice "$work/lattice.json" --out "$work/out.obj" 2>&1 | grep 'deformed')
    one_shot="$(echo "$line" | sed -E 's/.* in ([0-9.]+) ms.*/\1/')"
    python3 - "$blender_json" "$one_shot" "${crusher_ms[@]}" <<'PY'
import json, sys
b = json.loads(sys.argv[1])
one_shot = float(sys.argv[2])
crusher = float(sys.argv[3])
modifier = max(b["with_modifier"] - b["without_modifier"], 1e-9) * 1e3
n = b["vertices"]
on, off = b["with_modifier"] * 1e3, b["without_modifier"] * 1e3
print(f"{n:<10} {modifier:14.2f} {n / modifier / 1e3:16.1f} {n / crusher / 1e3:16.1f} {modifier / crusher:9.1f}x   (crusher {crusher:.2f} ms median, {one_shot:.2f} ms one-shot; Blender {b['blender']}: update {on:.2f} ms on, {off:.2f} ms off)")
PY
done
