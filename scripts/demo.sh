#!/usr/bin/env bash
# The README's main job: set up, build, generate the default table (the
# paper's ND sheet at 82.5 V) into tables/ with its charts, render a sample
# synthetic microscope scene and invert it, printing the summary.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
lutgen=build/lutgen/lutgen
invert=build/invert/invert
"$lutgen" table --config tables/nd-sheet-82.5V.toml --out tables/nd-sheet-82.5V.h5 \
  --chart tables/nd-sheet-82.5V.png
"$lutgen" chart --principle --out tables/principle-model.png
mkdir -p demo  # lutgen scene and invert create their --out folders in it
"$lutgen" scene --out demo/scene --width 512 --height 512 --d0 118 --roughness 30 --gain 0.8 \
  --noise 1 --bits 8 --model vgroove --grain-size 4 --seed 1 --height-step 0.01
"$invert" --image demo/scene/image.png --table tables/nd-sheet-82.5V.h5 --out demo/result \
  --height demo/scene/height.tiff --height-unit um --truth demo/scene/truth.h5 --quicklooks all
echo "demo: table tables/nd-sheet-82.5V.h5 (+ charts), scene demo/scene, inversion demo/result"
scripts/report demo/result
echo "demo: report demo/result/report.html"
