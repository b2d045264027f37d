"""The figures of ``scripts/report`` (paper numbering), each returning ``(fig, ax)``.

Image coordinates are drawn in µm (pixel index × pixel size); maps of the
inverted region in its pixels. The numbers beside each figure are computed in
:mod:`report_numbers` and :mod:`report_sections`; the global-fit figures are in
:mod:`report_global_fit`, the model comparison's in :mod:`report_comparison`.

References
----------
docs/model.md §0, §5, §6; CIE 15:2004 (chromaticity); colour-science plotting
conventions (return ``(fig, ax)``, ``**kwargs`` to ``plt.subplots``).
"""

import math

import numpy as np
from matplotlib.patches import Rectangle

from .plots import colormap_with_bad, matplotlib, plt
from .report_numbers import D65_XY

# Matplotlib settings of every report figure (report_sections applies them around the whole report).
REPORT_STYLE = {"font.size": 10, "figure.dpi": 100, "savefig.dpi": 110}


def plot_image_height(img, hmap_nm, region, px_um, **kw):
    """Fig. 2.2: image and height map side by side on the same µm axes."""
    fig, axs = plt.subplots(1, 2 if hmap_nm is not None else 1, figsize=(11 if hmap_nm is not None else 6, 4.8), **kw)
    axs = np.atleast_1d(axs)
    h, w = img.shape[:2]
    ext = (0, w * px_um, h * px_um, 0)
    axs[0].imshow(img, extent=ext)
    axs[0].set_title("microscope image")
    if hmap_nm is not None:
        im = axs[1].imshow(hmap_nm, extent=ext, cmap="viridis")
        fig.colorbar(im, ax=axs[1], label="height (nm)")
        axs[1].set_title("height map (registered, same pixels)")
    for a in axs:
        x, y, rw, rh = region
        a.add_patch(Rectangle((x * px_um, y * px_um), rw * px_um, rh * px_um, fill=False, ec="w", lw=1.5, ls="--"))
        a.set_xlabel("x (µm)")
        a.set_ylabel("y (µm)")
    fig.tight_layout()
    return fig, axs


def plot_tilt_hist(tilt, fit, **kw):
    """Fig. 2.3: tilt histogram with the two-Gaussian fit."""
    fig, ax = plt.subplots(figsize=(7, 4.5), **kw)
    t = tilt[np.isfinite(tilt)]
    top = max(1.0, float(np.percentile(t, 99.5))) if t.size else 1.0
    ax.hist(t, bins=np.arange(0, top + 0.25, 0.25), density=True, color="0.6", label="height-map tilt")
    if fit:
        xs = np.linspace(0, top, 600)
        tot = np.zeros_like(xs)
        for i, (m, s, wt) in enumerate(zip(fit["mean_deg"], fit["sigma_deg"], fit["weight"])):
            g = wt * np.exp(-0.5 * ((xs - m) / s) ** 2) / (s * math.sqrt(2 * math.pi))
            tot += g
            ax.plot(xs, g, ls="--", label=f"G{i + 1}: μ={m:.2f}°, σ={s:.2f}°, w={wt:.3f}")
        ax.plot(xs, tot, "k", lw=1.5, label="sum of the two Gaussians")
    ax.set_xlabel("tilt of the height-map normal (deg)")
    ax.set_ylabel("probability density (1/deg)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig, ax


def plot_flat(img, flat, zero, px_um, **kw):
    """Fig. 2.4: (a) flat region outlined; (b) the flat region masked to tilt exactly 0°."""
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.8), **kw)
    h, w = img.shape[:2]
    axs[0].imshow(img, extent=(0, w * px_um, h * px_um, 0))
    x, y, s = flat
    axs[0].add_patch(Rectangle((x * px_um, y * px_um), s * px_um, s * px_um, fill=False, ec="w", lw=2))
    axs[0].set_title("(a) flat region (tilt ≤ 3°, no shadow)")
    sub = img[y:y + s, x:x + s].astype(np.float64)
    z = zero[y:y + s, x:x + s]
    shown = np.where(z[..., None], sub, 0.15 * sub + 0.0)
    axs[1].imshow(np.clip(shown, 0, 255).astype(np.uint8),
                  extent=(x * px_um, (x + s) * px_um, (y + s) * px_um, y * px_um), interpolation="nearest")
    axs[1].set_title(f"(b) pixels of tilt exactly 0° ({int(z.sum())} px), others dimmed")
    for a in axs:
        a.set_xlabel("x (µm)")
        a.set_ylabel("y (µm)")
    fig.tight_layout()
    return fig, axs


def plot_d0_sweep(sweep, threshold, d0, **kw):
    """D0 sweep: mean ΔE00 against D0, the < threshold band and the minimum."""
    fig, ax = plt.subplots(figsize=(7, 4.5), **kw)
    ax.plot(sweep[:, 0], sweep[:, 1], "o-", ms=3, label="mean ΔE00 at θm = 0°")
    below = sweep[:, 1] < threshold
    ax.axhline(threshold, color="r", ls=":", label=f"ΔE00 = {threshold:g}")
    if below.any():
        ax.axvspan(sweep[below, 0].min(), sweep[below, 0].max(), color="g", alpha=0.15, label=f"ΔE00 < {threshold:g}")
    i = int(np.nanargmin(sweep[:, 1]))
    ax.plot(sweep[i, 0], sweep[i, 1], "r*", ms=14, label=f"minimum: D0 = {sweep[i, 0]:g} nm, ΔE00 = {sweep[i, 1]:.2f}")
    ax.axvline(d0, color="k", lw=0.8, ls="--", label=f"chosen D0 = {d0:g} nm")
    ax.set_xlabel("macro film thickness D0 (nm)")
    ax.set_ylabel("mean ΔE00 over the region")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig, ax


def plot_theta_hist(theta, stats, c, s, band=None, **kw):
    """Fig. 4.2: histogram of recovered θm with its symmetry numbers; ``band`` (edges, low, high), when
    given, is the per-bin range the pixels' own noise makes (drawn as a shaded step band)."""
    fig, ax = plt.subplots(figsize=(7, 4.5), **kw)
    ax.hist(theta, bins=np.arange(c[0] - 0.05, c[-1] + 0.1, 0.1), color="0.6", label="θm (0.1° bins)")
    if band is not None:
        edges, lo, hi = band
        ax.fill_between(edges[:-1], lo, hi, step="post", color="tab:orange", alpha=0.35, lw=0,
                        label="±2 SD from each pixel's σθm (noise)")
    ax.plot(c, s, "k", lw=1, label="5-bin moving average")
    ax.axvline(0, color="b", lw=0.8)
    ax.axvline(stats["mean_deg"], color="r", ls="--", label=f"mean {stats['mean_deg']:.3f}°")
    for p in (stats["side_peak_neg_deg"], stats["side_peak_pos_deg"]):
        if p is not None:
            ax.axvline(p, color="m", ls=":")
    ax.set_title(f"skewness {stats['skewness']:.3f}, side peaks "
                 f"{stats['side_peak_neg_deg']} / {stats['side_peak_pos_deg']} °", fontsize=10)
    ax.set_xlabel("recovered facet tilt θm (deg)")
    ax.set_ylabel("pixels per bin")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig, ax


def plot_xy(xy, locus, **kw):
    """Fig. 4.3: CIE 1931 xy diagram with spectral locus, D65 and the pixels (hexbin)."""
    lam, lx, ly = locus
    fig, axs = plt.subplots(1, 2, figsize=(11, 5), **kw)
    for k, a in enumerate(axs):
        a.plot(np.r_[lx, lx[0]], np.r_[ly, ly[0]], "k-", lw=1)
        if k == 0:
            for L in (460, 480, 500, 520, 540, 560, 580, 600, 620):
                i = np.argmin(abs(lam - L))
                a.annotate(f"{L}", (lx[i], ly[i]), fontsize=7, xytext=(3, 3), textcoords="offset points")
        if len(xy) > 500:
            hb = a.hexbin(xy[:, 0], xy[:, 1], gridsize=60 if k else 120, bins="log", cmap="inferno", mincnt=1)
        else:
            a.plot(xy[:, 0], xy[:, 1], ".", ms=2)
        a.plot(*D65_XY, "c+", ms=14, mew=2, label="D65 (0.3127, 0.3290)")
        a.set_xlabel("CIE 1931 x")
        a.set_ylabel("CIE 1931 y")
        a.set_aspect("equal")
    axs[0].set_xlim(0, 0.8)
    axs[0].set_ylim(0, 0.9)
    axs[0].set_title("spectral locus, white point, valid pixels")
    pts = np.vstack([xy, D65_XY])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.08 * max(hi - lo) + 1e-3
    axs[1].set_xlim(lo[0] - pad, hi[0] + pad)
    axs[1].set_ylim(lo[1] - pad, hi[1] + pad)
    axs[1].set_title("zoom on the pixels")
    if len(xy) > 500:
        fig.colorbar(hb, ax=axs[1], label="pixels per cell (log)")
    axs[0].legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig, axs


def plot_regions(img, regions, res_region, px_um, **kw):
    """Fig. 4.4: region locations and per-region xy scatter with the principal axis."""
    n = len(regions)
    fig, axs = plt.subplots(1, n + 1, figsize=(4.3 * (n + 1), 4.4), squeeze=False, **kw)
    axs = axs[0]
    rx, ry, rw, rh = res_region
    axs[0].imshow(img[ry:ry + rh, rx:rx + rw], extent=(rx * px_um, (rx + rw) * px_um, (ry + rh) * px_um, ry * px_um))
    axs[0].set_xlabel("x (µm)")
    axs[0].set_ylabel("y (µm)")
    axs[0].set_title("regions")
    colours = plt.cm.tab10.colors
    for i, r in enumerate(regions):
        col = colours[i % 10]
        ys, xs = r["_pix"]
        axs[0].plot((xs + rx + 0.5) * px_um, (ys + ry + 0.5) * px_um, "s", ms=2, color=col, alpha=0.5)
        axs[0].text((r["x"]) * px_um, r["y"] * px_um, f"R{i + 1}", color="w", fontsize=9, weight="bold",
                    bbox=dict(fc=col, alpha=0.8, pad=1))
        a = axs[i + 1]
        xy = r["_xy"]
        a.plot(xy[:, 0], xy[:, 1], ".", ms=3, color=col)
        mu, ax_ = np.array(r["mean_xy"]), np.array(r["axis"])
        span = np.vstack([xy, D65_XY])
        t = np.linspace(-1, 1, 2) * np.max(np.linalg.norm(span - mu, axis=1)) * 1.1
        a.plot(mu[0] + t * ax_[0], mu[1] + t * ax_[1], "k-", lw=1, label="principal axis")
        a.plot(*D65_XY, "c+", ms=12, mew=2, label="D65")
        a.set_title(f"R{i + 1}: {r['pixels']} px, var. frac. {r['variance_fraction']:.3f}\n"
                    f"white-pt dist {r['white_point_distance']:.4f}, σD {r['thickness_std_nm']:.2f} nm", fontsize=9)
        a.set_xlabel("CIE 1931 x")
        a.set_ylabel("CIE 1931 y")
        a.set_aspect("equal", adjustable="datalim")
        a.legend(fontsize=7)
    fig.tight_layout()
    return fig, axs


def plot_ambiguity(res, valid_mask, amb, threshold, **kw):
    """Ambiguity: the gap map, the ambiguous pixels, the gap histogram, alternative θm against θm."""
    fig, axs = plt.subplots(2, 2, figsize=(11, 9.2), **kw)
    gap = res["ambiguity_gap_de00"].astype(np.float64)
    h, w = gap.shape
    cmap = colormap_with_bad("magma", "0.55")  # masked pixels grey
    shown = np.ma.masked_array(np.clip(gap, 0.0, 3.0), mask=~valid_mask | ~np.isfinite(gap))
    im = axs[0, 0].imshow(shown, cmap=cmap, vmin=0.0, vmax=3.0, interpolation="nearest")
    noalt = valid_mask & ~np.isfinite(gap)
    if noalt.any():  # answered, but no alternative found: white
        over = np.zeros((h, w, 4))
        over[noalt] = (1, 1, 1, 1)
        axs[0, 0].imshow(over, interpolation="nearest")
    fig.colorbar(im, ax=axs[0, 0], label="ΔE00 gap (clipped to [0, 3])")
    axs[0, 0].set_title("ambiguity gap: best alternative − answer\n(grey: masked, white: no alternative)", fontsize=9)
    rgb = np.full((h, w, 3), 0.55)
    rgb[valid_mask] = (0.93, 0.93, 0.93)
    rgb[amb] = (0.85, 0.1, 0.1)
    axs[0, 1].imshow(rgb, interpolation="nearest")
    axs[0, 1].set_title(f"ambiguous pixels (mask 6, red): {int(amb.sum())} of {int(valid_mask.sum())}\n"
                        f"(light: unambiguous, grey: masked)", fontsize=9)
    for a in (axs[0, 0], axs[0, 1]):
        a.set_xlabel("x (px, inverted region)")
        a.set_ylabel("y (px)")
    g = gap[valid_mask & np.isfinite(gap)]
    if g.size:
        top = max(3.0, float(np.percentile(g, 99.5)))
        lo = min(0.0, float(g.min()))
        axs[1, 0].hist(g, bins=np.linspace(lo, top, 80), color="0.5", label="valid pixels")
    axs[1, 0].axvline(threshold, color="r", ls="--", label=f"--ambiguity-de {threshold:g}")
    axs[1, 0].set_xlabel("ΔE00 gap of the best alternative")
    axs[1, 0].set_ylabel("pixels per bin")
    axs[1, 0].legend(fontsize=8)
    th = res["theta_m_deg"].astype(np.float64)
    alt = res["alternative_theta_m_deg"].astype(np.float64)
    ok = valid_mask & np.isfinite(alt) & np.isfinite(th)
    a = axs[1, 1]
    if ok.any():
        lim = max(1.0, float(np.nanmax(np.abs(np.r_[th[ok], alt[ok]])))) * 1.05
        if ok.sum() > 500:
            hh = a.hist2d(th[ok], alt[ok], bins=90, range=[[-lim, lim], [-lim, lim]], cmap="inferno",
                          norm=matplotlib.colors.LogNorm(), cmin=1)
            fig.colorbar(hh[3], ax=a, label="pixels per cell (log)")
        else:
            a.plot(th[ok], alt[ok], ".", ms=3)
        a.plot([-lim, lim], [-lim, lim], "c:", lw=1, label="diagonal (same θm)")
        a.plot([-lim, lim], [lim, -lim], "g--", lw=1, label="anti-diagonal (other flank, −θm)")
        a.set_xlim(-lim, lim)
        a.set_ylim(-lim, lim)
        a.legend(fontsize=7, loc="upper left")
    a.set_aspect("equal")
    a.set_xlabel("answer θm (deg)")
    a.set_ylabel("alternative θm (deg)")
    a.set_title("alternative against answer", fontsize=9)
    fig.tight_layout()
    return fig, axs


def grain_colours(n, seed=12345):
    """n random but reproducible colours (HSV, bright), one per grain id."""
    rng = np.random.default_rng(seed)
    hsv = np.column_stack([rng.uniform(0, 1, n), rng.uniform(0.45, 1.0, n), rng.uniform(0.55, 1.0, n)])
    return matplotlib.colors.hsv_to_rgb(hsv) if n else np.zeros((0, 3))


def plot_grains(gid, gthk, hist, bin_nm, first_edge, **kw):
    """Grains: the grain-id map (seeded random colours), each grain's thickness, the thickness histogram."""
    fig, axs = plt.subplots(1, 3, figsize=(15.5, 4.8), **kw)
    n = len(gthk)
    cols = grain_colours(n)
    rgb = np.full(gid.shape + (3,), 0.15)
    inside = (gid >= 0) & (gid < n)
    rgb[inside] = cols[gid[inside]]
    axs[0].imshow(rgb, interpolation="nearest")
    axs[0].set_title(f"grain id ({n} grains, random colours; dark: no grain)", fontsize=9)
    tmap = np.full(gid.shape, np.nan)
    tmap[inside] = np.asarray(gthk, dtype=np.float64)[gid[inside]]
    cmap = colormap_with_bad("viridis", "0.15")  # no grain: dark
    im = axs[1].imshow(np.ma.masked_invalid(tmap), cmap=cmap, interpolation="nearest")
    fig.colorbar(im, ax=axs[1], label="grain thickness (nm)")
    axs[1].set_title("one thickness per grain", fontsize=9)
    for a in axs[:2]:
        a.set_xlabel("x (px, inverted region)")
        a.set_ylabel("y (px)")
    if hist:
        edges = first_edge + bin_nm * np.arange(len(hist) + 1)
        axs[2].stairs(hist, edges, fill=True, color="0.55")
        t = np.asarray(gthk, dtype=np.float64)
        axs[2].axvline(float(t.mean()), color="r", ls="--", label=f"mean {t.mean():.2f} nm")
        axs[2].legend(fontsize=8)
    axs[2].set_xlabel(f"grain thickness (nm, {bin_nm:g} nm bins)")
    axs[2].set_ylabel("grains per bin")
    axs[2].set_title("grain thickness histogram", fontsize=9)
    fig.tight_layout()
    return fig, axs
