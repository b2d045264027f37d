"""The numbers of ``scripts/report``: valid pixels, θm statistics, principal axes, grains, flat squares.

Each function computes one of the definitions in ``scripts/report``'s
docstring ("Definitions"), which ``scripts/report_check.py`` recomputes on its
own. Arrays are [height, width] over the inverted region (row-major from its
top-left pixel) unless a docstring says otherwise; xy arrays are [n, 2]
(CIE 1931 x, y).

References
----------
docs/model.md §5, §6; CIE 15:2004 (chromaticity, the D65 white point).
"""

import math
import re
from pathlib import Path

import numpy as np

D65_XY = (0.3127, 0.3290)  # CIE 15:2004 Table T.3, 2° observer
# Debian's colord-data: the CIE 1931 2° colour-matching functions (CGATS text).
CMF_FILE = Path("/usr/share/colord/cmf/CIE1931-2deg-XYZ.cmf")
# invert's mask codes, in code order (result.h5 "mask").
MASK_NAMES = ["valid", "shadow", "saturated", "non_finite_height", "outside_region", "beyond_max_de", "ambiguous", "outlier"]


def valid_pixels(res):
    """The valid pixels of a result: mask 0 (valid) or 6 (ambiguous: answered, flagged), finite θm and xy."""
    m = np.isin(res["mask"], (0, 6)) & np.isfinite(res["theta_m_deg"])
    xy = res["pixel_xy"]
    return m & np.isfinite(xy[..., 0]) & np.isfinite(xy[..., 1])


def skewness(v):
    """Population (biased) skewness m3 / m2^1.5 of a sample; 0 for a constant sample."""
    v = np.asarray(v, dtype=np.float64)
    d = v - v.mean()
    m2 = np.mean(d * d)
    return float(np.mean(d ** 3) / m2 ** 1.5) if m2 > 0 else 0.0


def side_peaks(theta, bin_deg=0.1, min_abs=2.5):
    """Histogram-smoothed highest local maxima beyond ±min_abs (°) on each side of 0°.

    min_abs = 2.5° leaves out the central peak (the paper: a peak at 0° and two
    small side peaks; at ±1° the central bump's flank was taken). Returns
    (negative peak °, positive peak ° — each None when there is none, bin
    centres °, smoothed counts): 0.1° bins, a 5-bin moving average.
    """
    theta = np.asarray(theta, dtype=np.float64)
    if theta.size == 0:
        return None, None, None, None
    lo = math.floor(theta.min() / bin_deg) * bin_deg - 3 * bin_deg
    hi = math.ceil(theta.max() / bin_deg) * bin_deg + 3 * bin_deg
    edges = np.arange(lo, hi + bin_deg / 2, bin_deg)
    h, edges = np.histogram(theta, bins=edges)
    c = 0.5 * (edges[:-1] + edges[1:])
    s = np.convolve(h.astype(np.float64), np.ones(5) / 5, mode="same")
    loc = np.zeros_like(s, dtype=bool)
    loc[1:-1] = (s[1:-1] > s[:-2]) & (s[1:-1] >= s[2:]) & (s[1:-1] > 0)
    out = []
    for sel in (loc & (c < -min_abs), loc & (c > min_abs)):
        idx = np.flatnonzero(sel)
        out.append(float(c[idx[np.argmax(s[idx])]]) if idx.size else None)
    return out[0], out[1], c, s


def pca_xy(xy):
    """Principal axis of xy points: mean, unit axis, variance fraction, white-point distance."""
    xy = np.asarray(xy, dtype=np.float64)
    mu = xy.mean(axis=0)
    cov = np.cov(xy.T, bias=True)
    w, v = np.linalg.eigh(cov)
    axis = v[:, 1]
    tot = w.sum()
    frac = float(w[1] / tot) if tot > 0 else 1.0
    d = np.array(D65_XY) - mu
    dist = float(abs(d[0] * axis[1] - d[1] * axis[0]))
    return mu, axis, frac, dist


def components(labels, valid):
    """4-connected components of equal label among valid pixels: list of (label, pixel indices)."""
    h, w = labels.shape
    seen = ~valid.copy()
    out = []
    for y0 in range(h):
        for x0 in range(w):
            if seen[y0, x0]:
                continue
            lab = labels[y0, x0]
            stack = [(y0, x0)]
            seen[y0, x0] = True
            pix = []
            while stack:
                y, x = stack.pop()
                pix.append(y * w + x)
                for yy, xx in ((y - 1, x), (y + 1, x), (y, x - 1), (y, x + 1)):
                    if 0 <= yy < h and 0 <= xx < w and not seen[yy, xx] and labels[yy, xx] == lab:
                        seen[yy, xx] = True
                        stack.append((yy, xx))
            out.append((int(lab), np.array(pix)))
    return out


def largest_square(ok):
    """Largest axis-aligned all-true square: (x, y, side)."""
    h, w = ok.shape
    dp = np.zeros((h + 1, w + 1), dtype=np.int32)
    best = (0, 0, 0)
    for y in range(h):
        row = ok[y]
        for x in range(w):
            if row[x]:
                v = 1 + min(dp[y, x + 1], dp[y + 1, x], dp[y, x])
                dp[y + 1, x + 1] = v
                if v > best[2]:
                    best = (x - v + 1, y - v + 1, int(v))
    return best


def spectral_locus():
    """CIE 1931 2° spectral locus (λ nm, x, y) from Debian's colord CGATS file."""
    text = CMF_FILE.read_text(encoding="utf-8", errors="replace")
    fmt = re.search(r"BEGIN_DATA_FORMAT(.*?)END_DATA_FORMAT", text, re.S).group(1).split()
    data = re.search(r"BEGIN_DATA(?!_FORMAT)(.*?)END_DATA", text, re.S).group(1).split()
    lam = np.array([float(f.split("_")[1]) for f in fmt])
    vals = np.array([float(v) for v in data]).reshape(-1, len(fmt))[:3]
    s = vals.sum(axis=0)
    keep = (s > 0) & (lam <= 700)  # beyond 700 nm the locus folds back on itself
    return lam[keep], vals[0, keep] / s[keep], vals[1, keep] / s[keep]


def tilt_from_height(h_nm, pixel_nm):
    """Tilt (deg) of the height map's normal from central differences, NaN where a neighbour is missing.

    ``h_nm``: heights (nm) [height, width]; ``pixel_nm``: the pixel pitch (nm).
    The gradient's x and y parts are (h[x+1] − h[x−1]) / 2p and likewise in y
    (the 5-point stencil); tilt = atan |∇h|.
    """
    gy, gx = np.full_like(h_nm, np.nan), np.full_like(h_nm, np.nan)
    gx[:, 1:-1] = (h_nm[:, 2:] - h_nm[:, :-2]) / (2 * pixel_nm)
    gy[1:-1, :] = (h_nm[2:, :] - h_nm[:-2, :]) / (2 * pixel_nm)
    return np.degrees(np.arctan(np.hypot(gx, gy)))


def grain_histogram(t, bin_nm, first_edge_nm):
    """Grains per thickness bin [first + k·bin, first + (k+1)·bin): counts for k = 0 .. max."""
    t = np.asarray(t, dtype=np.float64)
    t = t[np.isfinite(t)]
    if t.size == 0:
        return []
    k = np.floor((t - first_edge_nm) / bin_nm).astype(np.int64)
    if k.min() < 0:
        return None  # a grain below the first edge: caller picks another edge
    return [int(c) for c in np.bincount(k)]
