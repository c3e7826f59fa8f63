#!/usr/bin/env bash
# Every kind of output crusher writes, hashed: run before and after a refactor that must not
# change a byte, and diff the two lists.
#
#   tools/output-hashes.sh [CRUSHER] > before.txt   (CRUSHER defaults to target/release/crusher)
#
# Renders in every blend mode, normal mode, view and path; short animations of every built-in
# scene with their lattice dumps and GIFs; deformed OBJ and glTF files on the CPU and GPU;
# compare outputs; a headless replay of the viewer with a drag, its screenshot and recording.
# Timings are left out: they are printed, never written to these files (profile is not run).
set -euo pipefail

crusher=$(realpath "${1:-target/release/crusher}")
root=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
run() { "$crusher" -q "$@" > /dev/null; }

model="$root/tests/data/models/spot.obj"
for blend in top4 top8 top4-cont top8-cont full64 exact cpu; do
    run render --scene lander --frame 30 --size 160x120 --blend "$blend" --out "render-$blend.png"
    run render --model "$model" --lattice "$root/assets/lattices/flat-roof.json" --blend "$blend" \
        --size 160x120 --out "model-$blend.png"
    run render --scene lander --frame 30 --size 160x120 --blend "$blend" --prepass \
        --out "prepass-$blend.png"
done
run render --scene lander --frame 30 --size 160x120 --blend full64 --full64-path storage --out full64-storage.png
run render --scene lander --frame 30 --size 160x120 --blend full64 --full64-path attributes --out full64-attributes.png
run render --scene arm --frame 55 --size 160x120 --blend joints --out arm-joints.png
for normals in rest blended recompute; do
    run render --scene lander --frame 30 --size 160x120 --normals "$normals" --out "normals-$normals.png"
done
run render --scene lander --frame 30 --size 160x120 --blend exact --normals jacobian --out normals-jacobian.png
run render --scene lander --frame 30 --size 160x120 --blend cpu --normals jacobian --out normals-jacobian-cpu.png
for view in normals influence lattice; do
    run render --scene lander --frame 30 --size 160x120 --view "$view" --out "view-$view.png"
done
run render --scene taxi-anvil --frame 60 --size 160x120 --samples 4 --shade twoshad \
    --outline-width 2 --background 0.2,0.3,0.4 --eye 5,4,9 --out styled.png
run render --model "$root/tests/data/gltf/morph-cylinder.gltf" --size 160x120 --out morph.png

for scene in meteor-storm taxi-anvil lander lander-bspline arm cesium-walk; do
    run animate --scene "$scene" --frames 6 --size 96x72 --dump-lattice --out "animate-$scene"
done
run animate --scene arm --frames 4 --size 96x72 --blend joints --no-gif --out animate-arm-joints
run animate --scene lander --frames 4 --size 96x72 --blend cpu --normals jacobian --prepass --no-gif --out animate-lander-cpu

lattice="animate-lander/lattice_0005.json"
bspline="animate-lander-bspline/lattice_0005.json"
run deform --model "$model" --lattice "$root/assets/lattices/flat-roof.json" --normals blended --out deform-cpu.obj
run deform --model "$model" --lattice "$root/assets/lattices/flat-roof.json" --reference --out deform-reference.obj
run deform --model lander-car.obj --lattice "$lattice" --out deform-builtin/lander-car.obj
run deform --model lander-car.obj --lattice "$bspline" --normals jacobian --out deform-bspline.obj
for blend in top4 full64 exact; do
    run deform --model lander-car.obj --lattice "$lattice" --backend gpu --blend "$blend" --out "deform-gpu-$blend.obj"
done
run deform --model "$root/tests/data/gltf/figure-6-influences.gltf" --lattice "$lattice" --out deform-gltf/figure.gltf
run deform --model "$root/assets/models/gltf/RiggedFigure.gltf" --time 0.5 --out deform-posed/figure.gltf

run compare --scene lander --frame 30 --size 160x120 --modes top4,top8,full64,exact,cpu --out compare-lander
run compare --scene taxi-anvil --frames 40..44 --size 96x72 --modes top4,exact --out compare-sweep
run compare --images render-top4.png render-exact.png --out compare-images

mkdir view-out
printf '0 key v\n2 move 80 60\n3 press left\n4 move 95 40\n8 move 110 30\n12 release left\n14 key o\n' > drag.txt
run view --headless --scene lander --size 160x120 --script drag.txt --exit-after 20 \
    --screenshot view.png --record view-recording.txt --out view-out

find . -type f ! -name drag.txt -print0 | sort -z | xargs -0 sha256sum
