#!/usr/bin/env bash
# The README's "A fitted film index" and grain-mode figures: three 256² scenes
# (film index x 0.95, void fraction 0.2, the grain model) inverted with
# --fit film-index (scale and void) and in grain mode; the fitted values are
# written to bench/results/film_index.md.
#   scripts/film_index_figures.sh [WORKDIR]   (default: a temporary folder)
set -euo pipefail
cd "$(dirname "$0")/.."
L=build/lutgen/lutgen; I=build/invert/invert
w=${1:-$(mktemp -d)}
mkdir -p "$w"/{s95,sf20,o1,o2,o3}
$L table --d0 100:136:0.5 --theta=-10.5:10.5:0.25 --roughness 0:60:10 --out "$w/v.h5" --quiet >/dev/null
$L scene --out "$w/s95" --width 256 --height 256 --film-index-scale 0.95 --quiet >/dev/null
$L scene --out "$w/sf20" --width 256 --height 256 --film-void-fraction 0.2 --quiet >/dev/null
$I --image "$w/s95/image.png" --table "$w/v.h5" --out "$w/o1" --fit film-index --truth "$w/s95/truth.h5" --quiet >/dev/null
$I --image "$w/sf20/image.png" --table "$w/v.h5" --out "$w/o2" --fit film-index --film-index-model void --quiet >/dev/null
$I --image "$w/sf20/image.png" --table "$w/v.h5" --out "$w/o3" --fit film-index --quiet >/dev/null
python3 - "$w" > bench/results/film_index.md <<'PY'
import json, sys
w = sys.argv[1]
print("# Fitted film index (scripts/film_index_figures.sh)\n")
print("Scenes 256² (8-bit, 1 DN; D0 118 nm, α 30, g 0.8), table D0 100..136/0.5 nm, θm ±10.5/0.25°, α 0..60/10.\n")
print("| scene | model | fitted parameter | D0 (nm) | α | gain | objective (5 % trimmed mean ΔE00) | at the best coarse cell, reference index | θm RMS | fit (s) |")
print("|---|---|---|---|---|---|---|---|---|---|")
for scene, run in (("index × 0.95", "o1"), ("void fraction 0.2", "o2"), ("void fraction 0.2", "o3")):
    s = json.load(open(f"{w}/{run}/summary.json"))
    f = s["film_index"]
    t = s.get("truth", {}).get("theta_rms_deg")
    print(f"| {scene} | {f['model']} | {f['parameter']:.4f} | {s['d0_nm']:.2f} | {s['roughness']:.2f} | {s['gain']:.4f} "
          f"| {f['mean_delta_e00']:.3f} | {f['mean_delta_e00_reference_index']:.3f} "
          f"| {'' if t is None else f'{t:.3f}°'} | {s['timings_s'].get('fit_joint', 0):.1f} |")
PY
cat bench/results/film_index.md
