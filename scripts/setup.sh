#!/usr/bin/env bash
# Installs every Debian 12 package filmcolor needs and builds it.
# Non-interactive and idempotent; runs apt-get update first.
#   scripts/setup.sh            install packages, configure and build (Release) in build/
#   scripts/setup.sh --no-build install packages only
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  build-essential cmake pkg-config
  libhdf5-dev hdf5-tools          # table and result files
  libdeflate-dev                  # HDF5 chunks compressed on all threads
  colord-data                     # CIE 1931 2° CMFs and D65 (CGATS, /usr/share/colord)
  libyaml-cpp-dev                 # refractiveindex.info database files
  libcli11-dev nlohmann-json3-dev # command lines, JSON summaries
  libopencv-core-dev libopencv-imgproc-dev  # drawing the charts and quick-looks
  libpng-dev libtiff-dev libjpeg62-turbo-dev  # image files (common/io/image_codecs.h)
  libflann-dev liblz4-dev         # kd-tree search (invert)
  libgtest-dev libgmock-dev libbenchmark-dev  # tests and benchmarks
  python3 python3-numpy python3-matplotlib python3-h5py python3-pil  # scripts/ plots and the report
  python3-tifffile                # reading invert --export tiff as napari does (scripts/tiff_export_check.py)
  imagej default-jdk-headless     # ... and as Fiji/ImageJ does (its ij.jar; java runs tests/imagej/ImageJProbe.java)
  # scripts/fuzz.sh: clang with its sanitizer and libFuzzer runtimes (-fsanitize=fuzzer
  # comes from libclang-rt-14-dev; libfuzzer-14-dev is the stand-alone libFuzzer),
  # LLVM's OpenMP for clang, llvm-symbolizer for readable sanitizer stacks
  clang libclang-rt-14-dev libfuzzer-14-dev libomp-dev llvm
  ninja-build                     # scripts/fuzz.sh, sanitize.sh: builds several targets at once
  chromium                        # scripts/report_browser_check.py: report.html in a real (headless) browser
  chromium-driver                 # ... its WebDriver, /usr/bin/chromedriver
  python3-selenium                # ... driven from Python
  parallel                        # scripts/cluster/parallel_invert.sh: one invert process per chunk (GNU parallel)
)

sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  "${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  "${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  echo "setup: all ${#packages[@]} packages present" >&2
fi

if [ "${1:-}" != "--no-build" ]; then
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build build -j"$(nproc)"
fi
