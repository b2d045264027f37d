#!/usr/bin/python3
"""Check ``invert --export tiff`` with tifffile, as napari and Python users read the maps.

``scripts/tiff_export_check.py --table T.h5 [--lutgen L] [--invert I]``
renders a 48 × 32 ``lutgen scene`` at a pixel pitch of 250 nm, inverts it
with its height map and ``--pixel-size 250 --export tiff``, and checks every
``*.tif`` with tifffile (Debian's ``python3-tifffile``) against ``result.h5``
(h5py):

- one TIFF per image-shaped scalar dataset of result.h5 but ``node_index``
  (the list in ``invert/map_export.h``), none for a dataset that is absent;
- the array: shape, dtype (float32, uint8 for ``mask`` and
  ``order_ambiguous``) and values bit for bit, NaN included;
- the calibration: ``XResolution`` = ``YResolution`` = 40 000 pixels per cm
  with ``ResolutionUnit`` CENTIMETER, so 10⁴ / XResolution = 0.25 µm a pixel;
  ``TiffFile.is_imagej`` and ``imagej_metadata`` with ``unit`` ``um``,
  ``pixel_size_um`` 0.25, the map's ``quantity``, ``quantity_unit`` (deg for
  θm, nm for D) and ``vunit`` (float maps with a unit only);

then inverts once more without ``--pixel-size`` and checks that the TIFFs
carry no resolution tags, no ``unit`` and say ``pixel_size=unknown``, and
once in grain mode on a small L = 0 table (``grain_id.tif``: the ids as
float32, NaN for no grain). The CTest ``tiff_export_tifffile``.

With ``--imagej IJ_JAR`` (Debian's ``imagej``: ``/usr/share/java/ij.jar``)
every TIFF of the calibrated and the uncalibrated run is also opened by
ImageJ's own reader, headless (``tests/imagej/ImageJProbe.java``, run by
``java`` as a single-file program, which needs a JDK), and ImageJ must see
the unit µm and a pixel of 0.25 µm (no unit and 1 pixel without
``--pixel-size``) and every value of result.h5 bit for bit: what a Fiji user
measures. The CTest ``tiff_export_imagej``. Exits non-zero with one line per
failure.
"""

import shutil
import subprocess
import sys
import tempfile
from argparse import ArgumentParser
from pathlib import Path

import h5py
import numpy as np
import tifffile

sys.path.insert(0, str(Path(__file__).resolve().parent))
from filmcolor_tools.runners import ToolError, built_tool, run_tool  # noqa: E402

PIXEL_NM = 250
# Every map invert --export may write (invert/map_export.h), and its unit.
MAP_UNITS = {
    "theta_m_deg": "deg", "thickness_nm": "nm", "delta_e00": "", "mask": "", "d0_nm": "nm", "roughness": "",
    "tilt_deg": "deg", "height_nm": "nm", "ambiguity_gap_de00": "", "alternative_theta_m_deg": "deg",
    "alternative_thickness_nm": "nm", "alternative_d0_nm": "nm", "order_gap_de00": "", "order_ambiguous": "",
    "grain_id": "",
}
UINT8_MAPS = {"mask", "order_ambiguous"}


def same_bits(a, b):
    """Whether two arrays hold the same values bit for bit (NaN payloads included)."""
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    return a.tobytes() == b.tobytes()


def check_run(run, calibrated):
    """The failures of one invert output folder (see the module doc)."""
    errors = []
    with h5py.File(run / "result.h5", "r") as h5:
        for name, unit in MAP_UNITS.items():
            path = run / f"{name}.tif"
            if name not in h5:
                if path.exists():
                    errors.append(f"{path.name}: written, but result.h5 has no {name}")
                continue
            if not path.exists():
                errors.append(f"{path.name}: missing, but result.h5 has {name}")
                continue
            ref = h5[name][()]
            if name == "grain_id":
                ref = np.where(ref < 0, np.float32(np.nan), ref).astype(np.float32)
            with tifffile.TiffFile(path) as tif:
                data = tif.asarray()
                page = tif.pages[0]
                tags = page.tags
                meta = tif.imagej_metadata or {}
                if not tif.is_imagej:
                    errors.append(f"{path.name}: tifffile does not see an ImageJ description")
                want = np.uint8 if name in UINT8_MAPS else np.float32
                if data.dtype != want:
                    errors.append(f"{path.name}: dtype {data.dtype}, expected {np.dtype(want)}")
                elif not same_bits(data, ref.astype(want)):
                    errors.append(f"{path.name}: values differ from result.h5 {name}")
                if meta.get("quantity_unit") != (unit or "dimensionless"):
                    errors.append(f"{path.name}: quantity_unit {meta.get('quantity_unit')!r}, expected {unit!r}")
                if not meta.get("quantity"):
                    errors.append(f"{path.name}: no quantity in the description")
                want_vunit = unit if unit and name not in UINT8_MAPS else None
                if meta.get("vunit") != want_vunit:
                    errors.append(f"{path.name}: vunit {meta.get('vunit')!r}, expected {want_vunit!r}")
                if calibrated:
                    x, y, res_unit = tags.get("XResolution"), tags.get("YResolution"), tags.get("ResolutionUnit")
                    if x is None or y is None or res_unit is None:
                        errors.append(f"{path.name}: no resolution tags")
                        continue
                    per_cm = x.value[0] / x.value[1]
                    if x.value != y.value or abs(per_cm - 1e7 / PIXEL_NM) > 1e-6 * per_cm:
                        errors.append(f"{path.name}: resolution {x.value} / {y.value}, expected "
                                      f"{1e7 / PIXEL_NM:g} pixels per cm")
                    if res_unit.value != tifffile.RESUNIT.CENTIMETER:
                        errors.append(f"{path.name}: ResolutionUnit {res_unit.value!r}, expected CENTIMETER")
                    pixel_um = 1e4 / per_cm
                    if abs(pixel_um - PIXEL_NM / 1000) > 1e-9:
                        errors.append(f"{path.name}: pixel size {pixel_um} um from the tags, expected 0.25")
                    if meta.get("unit") != "um" or meta.get("pixel_size_um") != PIXEL_NM / 1000:
                        errors.append(f"{path.name}: ImageJ unit {meta.get('unit')!r}, pixel_size_um "
                                      f"{meta.get('pixel_size_um')!r}; expected 'um', 0.25")
                else:
                    if "XResolution" in tags or "unit" in meta:
                        errors.append(f"{path.name}: calibrated, but invert was not given --pixel-size")
                    if not str(meta.get("pixel_size", "")).startswith("unknown"):
                        errors.append(f"{path.name}: pixel_size {meta.get('pixel_size')!r}, expected unknown (...)")
    return errors


IMAGEJ_PROBE = Path(__file__).resolve().parent.parent / "tests" / "imagej" / "ImageJProbe.java"


def imagej_views(jar, paths):
    """What ImageJ sees in each TIFF: {path name: (header dict, float32 array)} (ImageJProbe's output)."""
    p = subprocess.run(["java", "-Djava.awt.headless=true", "-cp", str(jar), str(IMAGEJ_PROBE), *map(str, paths)],
                       capture_output=True, text=True)
    if p.returncode != 0:
        raise ToolError(f"ImageJProbe failed ({p.returncode}): {p.stderr.strip()[-300:]}")
    views, lines, i = {}, p.stdout.splitlines(), 0
    while i < len(lines):
        words = lines[i].split(" ")
        if words[0] != "file" or len(words) != 14:
            raise ToolError(f"ImageJProbe: unexpected line {lines[i][:80]!r}")
        head = dict(zip(words[2::2], words[3::2]))
        head["path"] = words[1]
        h, w = int(head["height"]), int(head["width"])
        rows = [np.array(line.split(" "), dtype=np.float32) for line in lines[i + 1:i + 1 + h]]
        views[Path(words[1]).name] = (head, np.vstack(rows).reshape(h, w))
        i += 1 + h
    return views


def check_imagej(run, calibrated, jar):
    """The failures of ImageJ's reading of one output folder's TIFFs (see the module doc)."""
    errors = []
    tifs = sorted(run.glob("*.tif"))
    views = imagej_views(jar, tifs)
    with h5py.File(run / "result.h5", "r") as h5:
        for path in tifs:
            head, data = views[path.name]
            name = path.stem
            ref = h5[name][()]
            if name == "grain_id":
                ref = np.where(ref < 0, np.nan, ref)
            if not same_bits(data, ref.astype(np.float32)):
                errors.append(f"{path.name}: ImageJ's values differ from result.h5 {name}")
            if calibrated:
                if head["unit"] not in ("\u00b5m", "um", "micron") or abs(float(head["pixel_width"]) - 0.25) > 1e-9 or \
                        abs(float(head["pixel_height"]) - 0.25) > 1e-9:
                    errors.append(f"{path.name}: ImageJ sees unit {head['unit']!r}, pixel "
                                  f"{head['pixel_width']} x {head['pixel_height']}; expected um, 0.25 x 0.25")
            elif float(head["pixel_width"]) != 1.0 or head["unit"] not in ("pixel", "pixels"):
                errors.append(f"{path.name}: ImageJ sees unit {head['unit']!r}, pixel {head['pixel_width']}; "
                              "expected an uncalibrated image")
    return errors


def main():
    ap = ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", required=True, help="a table covering lutgen scene's defaults (D0 118 nm, alpha 30)")
    ap.add_argument("--lutgen", default=str(built_tool("lutgen")), help="lutgen binary (default: %(default)s)")
    ap.add_argument("--invert", default=str(built_tool("invert")), help="invert binary (default: %(default)s)")
    ap.add_argument("--imagej", metavar="IJ_JAR", help="also read every TIFF with ImageJ (ij.jar; needs a JDK)")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="tiff_export_check."))
    errors = []
    try:
        run_tool([a.lutgen, "scene", "--out", tmp, "--width", 48, "--height", 32, "--pixel-size", PIXEL_NM,
                  "--seed", 5, "--quiet"], "lutgen scene")
        base = [a.invert, "--image", tmp / "image.png", "--table", a.table, "--height", tmp / "height.tiff",
                "--quicklooks", "none", "--export", "tiff", "--quiet"]
        run_tool(base + ["--out", tmp / "calibrated", "--pixel-size", PIXEL_NM], "invert --pixel-size")
        run_tool(base + ["--out", tmp / "uncalibrated"], "invert without --pixel-size")
        run_tool([a.lutgen, "table", "--out", tmp / "L0.h5", "--d0", "84:154:2", "--theta=-10:10:1",
                  "--roughness", "20:40:10", "--facet-length", 0, "--step-check-pairs", 0, "--quiet"],
                 "lutgen table (L = 0)")
        grain = [a.invert, "--image", tmp / "image.png", "--table", tmp / "L0.h5", "--mode", "grain",
                 "--quicklooks", "none", "--export", "tiff", "--quiet", "--pixel-size", PIXEL_NM]
        run_tool(grain + ["--out", tmp / "grain"], "invert --mode grain")
    except ToolError as e:
        errors.append(f"{e} (in {tmp})")
    if not errors:
        errors += [f"calibrated/{e}" for e in check_run(tmp / "calibrated", True)]
        errors += [f"uncalibrated/{e}" for e in check_run(tmp / "uncalibrated", False)]
        errors += [f"grain/{e}" for e in check_run(tmp / "grain", True)]
        if not (tmp / "grain" / "grain_id.tif").exists():
            errors.append("grain: no grain_id.tif")
        if a.imagej:
            try:
                errors += [f"imagej calibrated/{e}" for e in check_imagej(tmp / "calibrated", True, a.imagej)]
                errors += [f"imagej uncalibrated/{e}" for e in check_imagej(tmp / "uncalibrated", False, a.imagej)]
            except ToolError as e:
                errors.append(str(e))
        files = len(list((tmp / "calibrated").glob("*.tif")))
        if files < 6:
            errors.append(f"calibrated: only {files} TIFFs")
    for e in errors:
        print(f"tiff_export_check: {e}", file=sys.stderr)
    if not errors:
        print(f"tiff_export_check: ok ({files} maps, tifffile {tifffile.__version__}"
              f"{', and ImageJ' if a.imagej else ''})")
        shutil.rmtree(tmp)
    sys.exit(1 if errors else 0)


if __name__ == "__main__":
    main()
