#!/usr/bin/python3
"""Writes the binary seed files of the fuzz corpus (tests/fuzz/corpus/).

The seeds are checked in; this script says how they were made and remakes
them: ``/usr/bin/python3 tests/fuzz/corpus/make_seeds.py`` (Debian's
python3-numpy, python3-pil, python3-tifffile, python3-h5py).  Text seeds
(CSV, YAML, TOML) are written by hand beside them; the table seeds are made
by lutgen in the build (tests/fuzz/CMakeLists.txt).

Every image is a few pixels, so that a mutation lands in the headers and
the compressed data about as often as in the samples.
"""
import io
import os
import struct
import zlib

import h5py
import numpy as np
import tifffile
from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))


def write(folder, name, data):
    os.makedirs(os.path.join(HERE, folder), exist_ok=True)
    with open(os.path.join(HERE, folder, name), "wb") as f:
        f.write(data)


def pil_bytes(image, fmt, **options):
    out = io.BytesIO()
    image.save(out, fmt, **options)
    return out.getvalue()


def png_chunk(kind, payload):
    return (struct.pack(">I", len(payload)) + kind + payload +
            struct.pack(">I", zlib.crc32(kind + payload) & 0xFFFFFFFF))


def png_16bit(samples):
    """A 16-bit PNG of samples [h][w][c] (c = 1 grey, 3 RGB), filter None (PNG spec 1.2)."""
    h, w, c = samples.shape
    colour_type = {1: 0, 3: 2}[c]
    raw = b"".join(b"\0" + samples[y].astype(">u2").tobytes() for y in range(h))
    return (b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, colour_type, 0, 0, 0)) +
            png_chunk(b"IDAT", zlib.compress(raw, 9)) + png_chunk(b"IEND", b""))


def tiff_bytes(array, **options):
    out = io.BytesIO()
    tifffile.imwrite(out, array, **options)
    return out.getvalue()


def images(rng):
    rgb8 = rng.integers(0, 256, (3, 4, 3), dtype=np.uint8)
    rgb = Image.fromarray(rgb8, "RGB")
    write("image", "rgb8.png", pil_bytes(rgb, "PNG"))
    write("image", "rgba8.png", pil_bytes(Image.fromarray(rng.integers(0, 256, (3, 4, 4), dtype=np.uint8), "RGBA"), "PNG"))
    write("image", "palette.png", pil_bytes(rgb.convert("P", palette=Image.ADAPTIVE, colors=4), "PNG"))
    write("image", "grey8.png", pil_bytes(rgb.convert("L"), "PNG"))
    write("image", "rgb16.png", png_16bit(rng.integers(0, 65536, (3, 4, 3), dtype=np.uint16)))
    write("image", "baseline.jpg", pil_bytes(Image.fromarray(rng.integers(0, 256, (8, 8, 3), dtype=np.uint8)), "JPEG",
                                            quality=50))
    write("image", "progressive.jpg", pil_bytes(rgb, "JPEG", quality=50, progressive=True))
    write("image", "grey.jpg", pil_bytes(rgb.convert("L"), "JPEG", quality=50))
    write("image", "rgb24.bmp", pil_bytes(rgb, "BMP"))
    write("image", "palette8.bmp", pil_bytes(rgb.convert("P", palette=Image.ADAPTIVE, colors=4), "BMP"))
    write("image", "rgb8.tif", tiff_bytes(rgb8, photometric="rgb"))
    write("image", "rgb8_lzw.tif", pil_bytes(rgb, "TIFF", compression="tiff_lzw"))
    write("image", "rgb8_tiled_deflate.tif", tiff_bytes(np.tile(rgb8, (6, 4, 1)), photometric="rgb",
                                                       compression="zlib", tile=(16, 16)))
    write("image", "rgb16_planar_deflate.tif",
          tiff_bytes(rng.integers(0, 65536, (3, 3, 4), dtype=np.uint16), photometric="rgb", planarconfig="separate",
                     compression="zlib", predictor=True))
    write("image", "rgba8_bigendian.tif", tiff_bytes(rng.integers(0, 256, (3, 4, 4), dtype=np.uint8),
                                                    photometric="rgb", extrasamples=["unassalpha"], byteorder=">"))
    write("image", "palette.tif", pil_bytes(rgb.convert("P", palette=Image.ADAPTIVE, colors=4), "TIFF"))
    write("image", "cmyk.tif", pil_bytes(rgb.convert("CMYK"), "TIFF"))


def height_maps(rng):
    # First byte: bits 0-1 format (0 csv, 1 tif, 2 png, 3 h5), bit 2 unit nm, bit 3 scale 1 (fuzz_height_map.cpp).
    heights = rng.normal(0, 0.05, (4, 5)).astype(np.float32)
    write("height_map", "float32.tif", b"\x01" + tiff_bytes(heights, photometric="minisblack"))
    write("height_map", "float64_nm.tif", b"\x05" + tiff_bytes(heights.astype(np.float64) * 1000,
                                                              photometric="minisblack", compression="zlib"))
    codes = rng.integers(0, 65536, (4, 5, 1), dtype=np.uint16)
    write("height_map", "grey16.tif", b"\x09" + tiff_bytes(codes[:, :, 0], photometric="minisblack"))
    write("height_map", "grey16.png", b"\x02" + png_16bit(codes))
    for name, chunked in (("chunked.h5", True), ("contiguous_int16.h5", False)):
        out = io.BytesIO()
        with h5py.File(out, "w") as f:
            if chunked:
                f.create_dataset("height", data=heights, chunks=(2, 5), compression="gzip")
            else:
                f.create_dataset("height", data=(heights * 1000).astype(np.int16))
        write("height_map", name, (b"\x03" if chunked else b"\x07") + out.getvalue())


def table_attributes():
    # Inputs of fuzz_table_attributes.cpp: a groups byte, then float64 fields (little-endian).
    d = lambda *values: struct.pack("<%dd" % len(values), *values)
    write("table_attributes", "valid_table", b"\x00")
    write("table_attributes", "every_group_valid",
          b"\xff" + d(200, 1, 20) + d(95.047, 100, 108.883) + d(400, 100, 700) + b"\x19" +
          d(110, 120) + d(-5, 0, 5) + d(0, 30) + b"\x01" + b"\x03\x01\x00" + d(55) +
          b"\x04" + d(400, 2.5, 0, 500, 2.5, 0, 600, 2.5, 0, 700, 2.5, 0) +
          b"\x04" + d(400, 2.5, 3, 500, 2.5, 3, 600, 2.5, 3, 700, 2.5, 3) + b"\x04name" + b"value")
    write("table_attributes", "finer_grid_and_axes",
          b"\x0c" + d(380, 20, 780) + b"\x3f" + d(100, 110, 120, 130) + d(-10, -5, 0, 5) + d(0, 10, 20, 30))
    write("table_attributes", "nan_facet_length", b"\x01" + d(float("nan"), 1, 20))


if __name__ == "__main__":
    generator = np.random.default_rng(13)
    images(generator)
    height_maps(generator)
    table_attributes()
