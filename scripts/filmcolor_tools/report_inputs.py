"""The inputs of ``scripts/report``: one ``invert`` run, its image and height map, the ``--compare`` run.

:func:`load_report_inputs` reads and checks everything the report draws
before any figure is written, in this order:

1. The run (``result.h5``, ``summary.json``; :func:`io.load_invert_output`).
2. The ``--compare`` run, refused (one line) when it is the same folder, has
   another inverted region, or an image file of other content.
3. The image (the path stored in ``result.h5``, or ``--image``), which must
   hold the inverted region.
4. The height map when the run has one (``tilt_deg`` in ``result.h5``): the
   file stored in ``result.h5`` (or ``--height-map``) scaled to nm against
   the run's ``height_nm``, whose tilt is recomputed over the whole frame;
   without a readable file, the run's own region of ``height_nm`` and
   ``tilt_deg``.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from .io import InvertOutput, fail, file_digest, load_invert_output, resolve_stored_path, warn
from .report_numbers import tilt_from_height

REGION_ATTRS = ("region_x", "region_y", "region_w", "region_h")


@dataclass
class ReportInputs:
    """Everything the report draws from.

    ``image``: uint8 RGB [height, width, 3], the whole frame; ``region``: the
    inverted region (x, y, w, h) in image pixels; ``height_nm``, ``tilt_deg``:
    [height, width] over the whole frame (NaN where unknown), None when the run
    has no height map; ``given_regions``: the ``--region`` boxes (x, y, w, h,
    image pixels).
    """

    run: InvertOutput
    compare: InvertOutput
    image_path: Path
    image: np.ndarray
    region: tuple
    pixel_nm: float
    height_nm: np.ndarray
    tilt_deg: np.ndarray
    given_regions: list

    @property
    def pixel_um(self):
        return self.pixel_nm / 1000.0


def load_compare_run(compare, run):
    """The ``--compare`` run, refused when it is ``run``'s folder or inverted another region."""
    if Path(compare).samefile(run.folder):
        fail(f"--compare {compare}: the same folder as {run.folder}")
    other = load_invert_output(compare)
    if other.result["mask"].shape != run.result["mask"].shape or any(
            int(other.attrs.get(k, -1)) != int(run.attrs.get(k, -2)) for k in REGION_ATTRS):
        fail(f"--compare {compare}: inverted region differs from {run.folder}'s (not the same image and region)")
    return other


def check_compare_image(compare, image_path):
    """Refuse a ``--compare`` run whose image file has other content than ``image_path``."""
    other_image = resolve_stored_path(compare.attrs.get("image", ""), compare.folder)
    if other_image is None:
        warn(f"--compare {compare.folder}: its image '{compare.attrs.get('image')}' not found; "
             f"cannot confirm it is {image_path}")
    elif not other_image.samefile(image_path) and file_digest(other_image) != file_digest(image_path):
        fail(f"--compare {compare.folder}: its image {other_image} differs from {image_path}")


def load_image(run, override, region):
    """(path, uint8 RGB [height, width, 3]) of the run's image; it must hold the inverted region."""
    path = resolve_stored_path(run.attrs.get("image", ""), run.folder, override)
    if path is None:
        fail(f"image '{run.attrs.get('image')}' not found (pass --image)")
    try:
        image = np.asarray(Image.open(path).convert("RGB"))
    except (OSError, ValueError) as e:
        fail(f"image {path}: unreadable ({e})")
    x, y, w, h = region
    if image.shape[0] < y + h or image.shape[1] < x + w:
        fail(f"image {path} is {image.shape[1]} x {image.shape[0]} px, smaller than the inverted region "
             f"{x},{y},{w},{h}")
    return path, image


def load_height_and_tilt(run, override, frame_shape, region, pixel_nm):
    """(height nm, tilt °), each [height, width] over the whole frame, or (None, None) without a height map.

    The height file's unit is unknown: its scale to nm is the median ratio of
    the run's ``height_nm`` to the file over the inverted region (offsets do
    not change the tilt). An unreadable file or one of another size falls
    back to the run's region (NaN outside it), with a warning when unreadable.
    """
    res = run.result
    if "tilt_deg" not in res:
        return None, None
    x, y, w, h = region
    path = resolve_stored_path(run.attrs.get("height_map", ""), run.folder, override)
    if path is not None:
        try:
            raw = np.asarray(Image.open(path).convert("F"), dtype=np.float64)
            if raw.shape == frame_shape:
                ref = res["height_nm"].astype(np.float64)
                sub = raw[y:y + h, x:x + w]
                ok = np.isfinite(ref) & np.isfinite(sub) & (np.abs(sub) > 1e-12)
                scale = float(np.median(ref[ok] / sub[ok])) if ok.any() else 1000.0
                height_nm = raw * scale
                return height_nm, tilt_from_height(height_nm, pixel_nm)
        except Exception as e:  # any unreadable height map: the region's own tilt still gives the figures
            warn(f"height map {path}: {e}; using result.h5 tilt_deg")
    tilt_deg = np.full(frame_shape, np.nan)
    tilt_deg[y:y + h, x:x + w] = res["tilt_deg"]
    height_nm = np.full(frame_shape, np.nan)
    height_nm[y:y + h, x:x + w] = res["height_nm"]
    return height_nm, tilt_deg


def load_report_inputs(options):
    """Read and check the report's inputs (``options``: the parsed command line of ``scripts/report``)."""
    run = load_invert_output(options.dir)
    compare = load_compare_run(options.compare, run) if options.compare else None
    region = tuple(int(run.attrs[k]) for k in REGION_ATTRS)
    pixel_nm = float(run.attrs.get("pixel_size_nm", 200.0))
    image_path, image = load_image(run, options.image, region)
    if compare is not None:
        check_compare_image(compare, image_path)
    height_nm, tilt_deg = load_height_and_tilt(run, options.height_map, image.shape[:2], region, pixel_nm)
    return ReportInputs(run=run, compare=compare, image_path=image_path, image=image, region=region,
                        pixel_nm=pixel_nm, height_nm=height_nm, tilt_deg=tilt_deg,
                        given_regions=list(options.region))
