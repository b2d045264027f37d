#!/usr/bin/python3
"""An independent, vectorised numpy reference of ``lutgen table``.

The same forward model as the generator (docs/model.md §2), written the
straightforward array way: one broadcast over (D0, θm, λ) for the Airy
reflectance, a matrix product for XYZ, one broadcast over α for the lobe
weight and CIELAB.  It reads the same inputs as the generator — the CIE
tables of Debian's ``colord-data`` (CGATS, docs/model.md §2 "Colour data")
and a refractiveindex.info ``tabulated nk`` file for the substrate — and
evaluates the film's built-in Sellmeier formula.  It shares no code with the
C++ toolkit, so it is the "straightforward design" that the speed targets measure
``lutgen table`` against, and a cross-check of the table's colours.

Usage
-----
::

    /usr/bin/python3 bench/numpy_table.py                          # time the paper-sized grid
    /usr/bin/python3 bench/numpy_table.py --table T.h5             # ... and compare with a lutgen table

Options: ``--d0``, ``--theta``, ``--roughness`` (``START:STOP:STEP``, the
defaults are the paper-sized 161 × 481 × 40 grid, as
``lutgen table --d0 100:180:0.5 --theta=-12:12:0.05 --roughness 0:78:2``);
``--wavelengths`` (380:780:5); ``--substrate FILE`` (default
``tests/data/optics/Ti_Rakic1998_LD.yml``; give lutgen the same file with
``--substrate``); ``--colord-dir`` (``/usr/share/colord``); ``--facet-length``
(200 nm); ``--ambient-index`` (1); ``--repeat N`` (compute N times, report the best; 1);
``--chunk N`` (D0 values per broadcast block; 8); ``--table FILE`` (a table
written by ``lutgen table`` on the same grid: prints the largest |ΔLab| over
the nodes valid in both, and how many nodes differ in validity).

Prints ``numpy_compute_s`` (best of ``--repeat``: the model, from sampled
optical constants to Lab, float32 storage and the valid mask; inputs read
before the clock starts, nothing written), the node counts and, with
``--table``, ``max_abs_delta_lab``.  Run it with Debian's ``/usr/bin/python3``
(numpy and h5py).

References
----------
Born & Wolf, Principles of Optics, §1.5.2 (Fresnel) and §1.6.4 eq. 58 (Airy);
CIE 015:2018 (XYZ, CIELAB); docs/model.md §2.1–2.8 for every step below.
"""

import argparse
import os
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
KAPPA_EPS = (6.0 / 29.0) ** 3  # CIELAB linear-segment threshold (docs/model.md §2.8)


def parse_axis(text):
    """``START:STOP:STEP`` as start + i·step up to STOP inclusive (as lutgen's ParseAxisSpec), or one value."""
    if ":" not in text:
        return np.array([float(text)])
    start, stop, step = (float(v) for v in text.split(":"))
    n = int(np.floor((stop - start) / step + 1e-9)) + 1
    return np.round(start + step * np.arange(n), 9)


def read_cgats(path):
    """(wavelengths nm, [sets × bands]) of a colord CGATS spectral file."""
    with open(path, encoding="utf-8") as f:
        lines = f.read().splitlines()
    keys = {}
    rows, in_data = [], False
    for line in lines:
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "BEGIN_DATA":
            in_data = True
        elif parts[0] == "END_DATA":
            in_data = False
        elif in_data:
            rows.append([float(v) for v in parts])
        elif len(parts) == 2:
            keys[parts[0]] = parts[1]
    bands = int(keys["SPECTRAL_BANDS"])
    wl = np.linspace(float(keys["SPECTRAL_START_NM"]), float(keys["SPECTRAL_END_NM"]), bands)
    data = np.array(rows)
    if data.shape[1] != bands:
        sys.exit(f"{path}: {data.shape[1]} values per set, expected {bands}")
    return wl, data


def colorimetric_weights(colord_dir, wl):
    """W_x, W_y, W_z per wavelength, 100 · E x̄ / Σ E ȳ (docs/model.md §2.7), as an [nλ, 3] matrix."""
    cmf_wl, cmf = read_cgats(os.path.join(colord_dir, "cmf", "CIE1931-2deg-XYZ.cmf"))
    e_wl, e = read_cgats(os.path.join(colord_dir, "illuminant", "CIE-D65.sp"))
    illuminant = np.interp(wl, e_wl, e[0])
    xyz_bar = np.stack([np.interp(wl, cmf_wl, cmf[c]) for c in range(3)], axis=1)
    weights = illuminant[:, None] * xyz_bar
    return 100.0 * weights / np.sum(weights[:, 1])


def read_tabulated_nk(path, wl):
    """N = n + ik of a refractiveindex.info ``tabulated nk`` file (λ in µm), linear in λ on `wl` (nm)."""
    rows, in_data = [], False
    with open(path, encoding="utf-8") as f:
        for line in f:
            text = line.strip().removeprefix("- ")
            if text.startswith("type:"):
                in_data = text.split(":", 1)[1].strip() == "tabulated nk"
            elif in_data and text and text[0].isdigit():
                rows.append([float(v) for v in text.split()])
            elif in_data and rows and not text[:1].isdigit():
                in_data = False
    table = np.array(rows)
    lam_nm = table[:, 0] * 1000.0
    if wl[0] < lam_nm[0] or wl[-1] > lam_nm[-1]:
        sys.exit(f"{path}: covers {lam_nm[0]:g}-{lam_nm[-1]:g} nm, the grid needs {wl[0]:g}-{wl[-1]:g} nm")
    return np.interp(wl, lam_nm, table[:, 1]) + 1j * np.interp(wl, lam_nm, table[:, 2])


def bodurov_sellmeier(wl):
    """TiO2 anatase, n² = 1 + 4.6796 λ²/(λ² − 0.2002148²), λ in µm, k = 0 (docs/model.md §2 "Materials")."""
    l2 = (wl / 1000.0) ** 2
    return np.sqrt(1.0 + 4.6796 * l2 / (l2 - 0.2002148**2)) + 0j


def normal_component(N, s):
    """q = sqrt(N² − s²) on the decaying branch, propagating lossless waves forward (docs/model.md §2.4)."""
    q2 = N * N - s * s
    q = np.sqrt(q2)
    lossless_propagating = (np.imag(N) == 0) & (q2.real > 0)
    flip = ~lossless_propagating & ((q.imag < 0) | ((q.imag == 0) & (q.real < 0)))
    return np.where(flip, -q, q)


def column_terms(n0, N1, N2, theta_rad, wl):
    """Per (θm, λ): r01, r12 for s and p, the phase rate 4πi q1/λ and the trapping mask (docs/model.md §2.2–2.4)."""
    s = N1[None, :] * np.sin(np.abs(theta_rad))[:, None]  # Snell's invariant from the film angle |θm|
    q0, q1, q2 = normal_component(n0 + 0j, s), normal_component(N1[None, :], s), normal_component(N2[None, :], s)
    r01s, r12s = (q0 - q1) / (q0 + q1), (q1 - q2) / (q1 + q2)
    a, b = N1**2 * q0, n0**2 * q1
    r01p = (a - b) / (a + b)
    a, b = N2**2 * q1, N1**2 * q2
    r12p = (a - b) / (a + b)
    rate = 4j * np.pi * q1 / wl[None, :]
    trapped = N1.real[None, :] * np.sin(2 * np.abs(theta_rad))[:, None] >= n0
    return r01s, r12s, r01p, r12p, rate, trapped


def round_trip_phasor(rate, D):
    """e^{2iβ} = exp(rate · D) for rate = 4πi q1/λ [nθ, nλ] and D [c, nθ] (§2.4), as e^{Re} (cos + i sin)."""
    phase = D[:, :, None] * rate.imag[None, :, :]
    e = np.empty(phase.shape, np.complex128)
    np.cos(phase, out=e.real)  # numpy's cos/sin are SIMD loops; its complex exp is several times slower
    np.sin(phase, out=e.imag)
    e *= np.exp(D[:, :, None] * rate.real[None, :, :])  # |e| < 1 in an absorbing film
    return e


def airy_r_squared(r01, r12, e):
    """|r|² = |r01 + r12 e|² / |1 + r01 r12 e|² (Born & Wolf §1.6.4 eq. 58; §2.4), without a complex division."""
    num = r12 * e
    num += r01
    den = (r01 * r12) * e
    den += 1.0
    return (num.real**2 + num.imag**2) / (den.real**2 + den.imag**2)


def xyz_to_lab(xyz, white):
    """CIELAB of XYZ (last axis) relative to `white` (docs/model.md §2.8)."""
    t = xyz / white
    f = np.where(t > KAPPA_EPS, np.cbrt(t), t * (841.0 / 108.0) + 4.0 / 29.0)
    lab = np.empty(f.shape, np.float32)
    lab[..., 0] = 116.0 * f[..., 1] - 16.0
    lab[..., 1] = 500.0 * (f[..., 0] - f[..., 1])
    lab[..., 2] = 200.0 * (f[..., 1] - f[..., 2])
    return lab


def compute_table(d0, theta_deg, alpha, N1, N2, weights, n0, facet_length_nm, wl, chunk):
    """(lab float32 [nD0, nθ, nα, 3], valid uint8 [nD0, nθ, nα]) of the forward model."""
    theta = np.deg2rad(theta_deg)
    r01s, r12s, r01p, r12p, rate, trapped = column_terms(n0, N1, N2, theta, wl)
    white = weights.sum(axis=0)
    lobe = np.cos(theta)[:, None] ** alpha[None, :]  # w = cos(θm)^α, [nθ, nα] (§2.5)
    beyond_cutoff = N1.real.max() * np.sin(2 * np.abs(theta)) >= n0  # §2.3
    lab = np.empty((d0.size, theta.size, alpha.size, 3), np.float32)
    valid = np.empty((d0.size, theta.size, alpha.size), np.uint8)
    for lo in range(0, d0.size, chunk):
        D = d0[lo:lo + chunk, None] + facet_length_nm * np.tan(theta)[None, :]  # paper eq. 1, [c, nθ]
        e = round_trip_phasor(rate, np.maximum(D, 0.0))  # [c, nθ, nλ]
        R = 0.5 * (airy_r_squared(r01s, r12s, e) + airy_r_squared(r01p, r12p, e))  # unpolarised (§2.4)
        R[:, trapped] = 0.0
        xyz0 = R @ weights  # [c, nθ, 3] at w = 1 (§2.7)
        block_lab = xyz_to_lab(xyz0[:, :, None, :] * lobe[None, :, :, None], white)  # §2.6, §2.8
        ok = (D >= 0)[:, :, None] & ~beyond_cutoff[None, :, None] & (block_lab[..., 0] >= 1.0)
        block_lab[~ok] = 0.0  # invalid nodes carry no colour (D < 0; the rest compare only where valid)
        lab[lo:lo + chunk] = block_lab
        valid[lo:lo + chunk] = ok
    return lab, valid


def compare(path, d0, theta_deg, alpha, lab, valid):
    """Largest |ΔLab| over nodes valid in both, and the count of nodes whose validity differs."""
    import h5py

    with h5py.File(path, "r") as f:
        for name, want in (("D0_nm", d0), ("theta_m_deg", theta_deg), ("roughness", alpha)):
            got = f["axes"][name][...]
            if got.shape != want.shape or np.max(np.abs(got - want)) > 1e-9:
                sys.exit(f"{path}: axis {name} differs from this grid ({got.size} against {want.size} values)")
        table_lab = f["lab"][...]
        table_valid = f["valid"][...]
    both = (table_valid != 0) & (valid != 0)
    delta = np.abs(table_lab.astype(np.float64) - lab.astype(np.float64))[both]
    return float(delta.max()) if delta.size else 0.0, int(np.count_nonzero((table_valid != 0) != (valid != 0)))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--d0", default="100:180:0.5")
    p.add_argument("--theta", default="-12:12:0.05")
    p.add_argument("--roughness", default="0:78:2")
    p.add_argument("--wavelengths", default="380:780:5")
    p.add_argument("--substrate", default=os.path.join(REPO, "tests", "data", "optics", "Ti_Rakic1998_LD.yml"))
    p.add_argument("--colord-dir", default="/usr/share/colord")
    p.add_argument("--facet-length", type=float, default=200.0)
    p.add_argument("--ambient-index", type=float, default=1.0)
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--chunk", type=int, default=8)
    p.add_argument("--table")
    a = p.parse_args()

    d0, theta_deg, alpha, wl = (parse_axis(v) for v in (a.d0, a.theta, a.roughness, a.wavelengths))
    weights = colorimetric_weights(a.colord_dir, wl)
    N1, N2 = bodurov_sellmeier(wl), read_tabulated_nk(a.substrate, wl)
    best = float("inf")
    for _ in range(a.repeat):
        start = time.perf_counter()
        lab, valid = compute_table(d0, theta_deg, alpha, N1, N2, weights, a.ambient_index, a.facet_length, wl,
                                   a.chunk)
        best = min(best, time.perf_counter() - start)
    print(f"grid: {d0.size} x {theta_deg.size} x {alpha.size} = {lab.shape[0] * lab.shape[1] * lab.shape[2]} nodes,"
          f" {wl.size} wavelengths")
    print(f"valid_nodes: {int(np.count_nonzero(valid))}")
    print(f"numpy_compute_s: {best:.4f}")
    if a.table:
        max_delta, mismatched = compare(a.table, d0, theta_deg, alpha, lab, valid)
        print(f"max_abs_delta_lab: {max_delta:.3g}")
        print(f"validity_mismatches: {mismatched}")


if __name__ == "__main__":
    main()
