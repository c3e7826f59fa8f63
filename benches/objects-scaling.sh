#!/usr/bin/env bash
# How a frame's cost grows with the objects: `crusher profile --objects N` for each N (the
# scene's objects repeated on a grid, each in its own cell), every mode interleaved frame by
# frame, the image not read back (the draw alone). Prints one markdown row per N and mode:
# the frame, the simulation's own steps, its contacts between objects, and the draw (the frame
# less simulation, contacts and palette), medians in ms.
#   benches/objects-scaling.sh [SCENE [COUNTS [MODES [FRAMES]]]] [-- EXTRA PROFILE OPTIONS]
#   benches/objects-scaling.sh junkyard "1 8 64 128 256" rest,top4,full64,exact,cpu 20
set -euo pipefail
cd "$(dirname "$0")/.."
scene="${1:-junkyard}"
counts="${2:-1 8 64 128 256}"
modes="${3:-rest,top4,full64,exact,cpu}"
frames="${4:-20}"
extra=()
if [ "$#" -gt 4 ] && [ "$5" = "--" ]; then
    extra=("${@:6}")
fi
cargo build --release --quiet
crusher=target/release/crusher
work=target/objects-scaling
mkdir -p "$work"
echo "| objects | vertices | mode | frame | simulate | contacts | draw |"
echo "|---:|---:|---|---:|---:|---:|---:|"
for n in $counts; do
    out="$work/$scene-$n"
    "$crusher" -q profile --scene "$scene" --objects "$n" --modes "$modes" \
        --frames "$frames" --warmup 3 --no-readback "${extra[@]}" --out "$out" >/dev/null
    python3 - "$out/profile.json" "$out/profile.csv" <<'PY'
import csv, json, statistics, sys
p = json.load(open(sys.argv[1]))
rows = list(csv.DictReader(open(sys.argv[2])))
for m in p["modes"]:
    mine = [r for r in rows if r["mode"] == m["mode"]]
    med = lambda f: statistics.median(f(r) for r in mine)
    ms = lambda r, phase: float(r[phase + "_ms"])
    total = med(lambda r: ms(r, "total"))
    simulate = med(lambda r: ms(r, "simulate"))
    contacts = med(lambda r: ms(r, "contacts"))
    draw = med(lambda r: ms(r, "total") - ms(r, "simulate") - ms(r, "contacts") - ms(r, "palette"))
    print(f"| {p['objects']} | {p['vertices']:,} | {m['mode']} | {total:.2f} | "
          f"{simulate:.2f} | {contacts:.2f} | {draw:.2f} |")
PY
done
