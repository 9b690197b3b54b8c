"""Histogram-of-oriented-gradients features for many patches at once (section IV-B).

:func:`hog_features` computes, for a whole batch of equally sized patches, exactly the
descriptor of ``skimage.feature.hog(patch, orientations, pixels_per_cell,
cells_per_block, block_norm="L2-Hys", channel_axis=-1)`` (the tests check this), but as
array operations over the batch instead of one call per patch:

1. central-difference gradients per colour channel (zero on the patch border), keeping
   at each pixel the channel of largest gradient magnitude;
2. unsigned orientation in [0, 180) degrees, hard-assigned to ``orientations`` bins;
   each cell's histogram is the mean gradient magnitude per bin over its pixels;
3. overlapping blocks of ``cells_per_block`` cells (stride one cell), each L2-normalised,
   clipped at 0.2 and renormalised (L2-Hys);
4. flattened in the order (block row, block col, cell row, cell col, orientation).

Two implementations give the same bytes (the tests compare them): numpy array operations
over the batch (``method="numpy"``, the readable reference) and one compiled loop per patch
(``method="compiled"``, the default; numba), which reads the orientation bin of every integer
gradient pair and the magnitude of every integer squared norm from small tables built by the
reference's own arithmetic, so that both round identically.
"""
from __future__ import annotations

from functools import lru_cache

import cv2
import numba
import numpy as np

# patch side (px), cell side (px), cells per block side, orientation bins
HOG_DEFAULTS = {"patch_size": 36, "pixels_per_cell": 6, "cells_per_block": 2, "orientations": 9}
_EPS = 1e-5


def hog_shape(patch_size: int = HOG_DEFAULTS["patch_size"], pixels_per_cell: int = HOG_DEFAULTS["pixels_per_cell"],
              cells_per_block: int = HOG_DEFAULTS["cells_per_block"],
              orientations: int = HOG_DEFAULTS["orientations"]) -> tuple[int, int, int, int, int]:
    """(n_blocks, n_blocks, cells_per_block, cells_per_block, orientations) of a square patch."""
    n_cells = patch_size // pixels_per_cell
    n_blocks = n_cells - cells_per_block + 1
    if n_blocks < 1:
        raise ValueError(f"a {patch_size} px patch holds {n_cells} cells of {pixels_per_cell} px: "
                         f"too few for blocks of {cells_per_block} cells")
    return (n_blocks, n_blocks, cells_per_block, cells_per_block, orientations)


def hog_dim(**kw) -> int:
    return int(np.prod(hog_shape(**kw)))


def _orientation_bins(gr: np.ndarray, gc: np.ndarray, orientations: int) -> np.ndarray:
    """Unsigned orientation bin of each gradient (row component ``gr``, column ``gc``, float32
    arrays of integer values), in [0, orientations)."""
    # fold the gradient into the upper half plane [0, 180) degrees, then count the bin edges
    # it lies at or beyond (exact integer-gradient comparisons instead of an arctan per pixel)
    flip = (gr < 0) | ((gr == 0) & (gc < 0))
    gr = np.where(flip, -gr, gr)
    gc = np.where(flip, -gc, gc)
    # in the upper half plane the angle grows as gc / gr falls, so the bin is the number of
    # edges phi_k whose cotangent is >= gc / gr (gr == 0 is angle 0, bin 0)
    cot = np.sort(1.0 / np.tan(np.pi * np.arange(1, orientations) / orientations))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(gr > 0, gc / np.where(gr > 0, gr, 1), np.inf)
    return (orientations - 1) - np.searchsorted(cot, ratio, side="left")


def _cell_histograms(patches: np.ndarray, ppc: int, orientations: int) -> np.ndarray:
    """(M, s, s, 3) uint8 -> (M, n_cells, n_cells, orientations) float64 mean magnitudes."""
    x = patches.astype(np.float32)
    M, S = x.shape[0], x.shape[1]
    g_row = np.zeros_like(x)
    g_col = np.zeros_like(x)
    np.subtract(x[:, 2:], x[:, :-2], out=g_row[:, 1:-1])
    np.subtract(x[:, :, 2:], x[:, :, :-2], out=g_col[:, :, 1:-1])
    m2 = g_row * g_row + g_col * g_col
    best = m2.argmax(axis=-1)[..., None]          # dominant colour channel per pixel
    gr = np.take_along_axis(g_row, best, -1)[..., 0]
    gc = np.take_along_axis(g_col, best, -1)[..., 0]
    mag = np.sqrt(np.take_along_axis(m2, best, -1)[..., 0], dtype=np.float64)
    bins = _orientation_bins(gr, gc, orientations)
    nc = S // ppc
    cell = np.minimum(np.arange(S) // ppc, nc)       # pixels beyond the last full cell -> dropped
    keep = (cell[:, None] < nc) & (cell[None, :] < nc)
    cidx = np.where(keep, cell[:, None] * nc + np.minimum(cell[None, :], nc - 1), 0)
    flat = (np.arange(M)[:, None, None] * (nc * nc) + cidx[None]) * orientations + bins
    w = np.where(keep[None], mag, 0.0)
    hist = np.bincount(flat.ravel(), weights=w.ravel(), minlength=M * nc * nc * orientations)
    return hist.reshape(M, nc, nc, orientations) / (ppc * ppc)


@lru_cache(maxsize=8)
def _orientation_table(orientations: int) -> np.ndarray:
    """(511, 511) uint8: the bin of every gradient pair (g_row, g_col) in [-255, 255]^2 of a
    uint8 image (index + 255), by the reference's own :func:`_orientation_bins`."""
    g = np.arange(-255, 256, dtype=np.float32)
    gr, gc = np.meshgrid(g, g, indexing="ij")
    table = _orientation_bins(gr, gc, orientations).astype(np.uint8)
    table.setflags(write=False)
    return table


# every squared gradient norm of a uint8 image is an integer <= 2 * 255^2
_SQRT_TABLE = np.sqrt(np.arange(2 * 255 * 255 + 1, dtype=np.float64))


@numba.njit(cache=True, nogil=True)
def _cell_histograms_loop(patches, ppc, bins, sqrt_table, orientations):  # pragma: no cover (compiled)
    M, S = patches.shape[0], patches.shape[1]
    o = orientations
    nc = S // ppc
    lim = nc * ppc                      # pixels beyond the last full cell are dropped
    hist = np.zeros((M, nc * nc * o))
    for m in range(M):
        P = patches[m]
        for r in range(lim):
            inner_row = 0 < r < S - 1   # central differences are zero on the border
            base = (r // ppc) * nc
            for c in range(lim):
                inner_col = 0 < c < S - 1
                best, br, bc = -1, 0, 0
                for ch in range(3):
                    gr = (np.int32(P[r + 1, c, ch]) - np.int32(P[r - 1, c, ch])) if inner_row else 0
                    gc = (np.int32(P[r, c + 1, ch]) - np.int32(P[r, c - 1, ch])) if inner_col else 0
                    m2 = gr * gr + gc * gc
                    if m2 > best:       # the first channel of largest magnitude, as argmax
                        best, br, bc = m2, gr, gc
                # pixels are added in row-major order, as the reference's bincount does
                hist[m, (base + c // ppc) * o + bins[br + 255, bc + 255]] += sqrt_table[best]
        for j in range(nc * nc * o):
            hist[m, j] = hist[m, j] / (ppc * ppc)
    return hist.reshape(M, nc, nc, o)


@numba.njit(cache=True, nogil=True)
def _pairwise_sum(a, n):  # pragma: no cover (compiled)
    """numpy's summation order for a contiguous float64 run of 8 <= n <= 128 values (eight
    interleaved partial sums, combined as a tree, then the tail), so the norms round alike."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
    i = 8
    while i < n - n % 8:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[i]
        i += 1
    return res


@numba.njit(cache=True, nogil=True)
def _blocks_loop(hist, cpb, eps2):  # pragma: no cover (compiled)
    M, nc, o = hist.shape[0], hist.shape[1], hist.shape[3]
    nb = nc - cpb + 1
    L = cpb * cpb * o
    out = np.empty((M, nb, nb, L))
    v = np.empty(L)
    sq = np.empty(L)
    for m in range(M):
        for bi in range(nb):
            for bj in range(nb):
                k = 0
                for r in range(cpb):
                    for c in range(cpb):
                        for b in range(o):
                            v[k] = hist[m, bi + r, bj + c, b]
                            k += 1
                for k in range(L):
                    sq[k] = v[k] * v[k]
                norm = np.sqrt(0.0 + _pairwise_sum(sq, L) + eps2)
                for k in range(L):
                    v[k] = min(v[k] / norm, 0.2)
                    sq[k] = v[k] * v[k]
                norm = np.sqrt(0.0 + _pairwise_sum(sq, L) + eps2)
                for k in range(L):
                    out[m, bi, bj, k] = v[k] / norm
    return out


def _blocks(hist: np.ndarray, cpb: int) -> np.ndarray:
    """(M, nc, nc, o) -> (M, nb, nb, cpb, cpb, o) L2-Hys normalised blocks."""
    M, nc, _, o = hist.shape
    nb = nc - cpb + 1
    blocks = np.empty((M, nb, nb, cpb, cpb, o))
    for r in range(cpb):
        for c in range(cpb):
            blocks[:, :, :, r, c] = hist[:, r:r + nb, c:c + nb]
    flat = blocks.reshape(M, nb, nb, -1)
    out = flat / np.sqrt((flat ** 2).sum(-1, keepdims=True) + _EPS ** 2)
    out = np.minimum(out, 0.2)
    out = out / np.sqrt((out ** 2).sum(-1, keepdims=True) + _EPS ** 2)
    return out.reshape(blocks.shape)


def hog_features(patches, pixels_per_cell: int = HOG_DEFAULTS["pixels_per_cell"],
                 cells_per_block: int = HOG_DEFAULTS["cells_per_block"],
                 orientations: int = HOG_DEFAULTS["orientations"],
                 chunk: int = 256, dtype=np.float32, method: str = "compiled") -> np.ndarray:
    """HOG descriptors of a batch of square RGB patches.

    Args:
        patches: (M, s, s, 3) uint8 (or (s, s, 3) for one patch).
        pixels_per_cell, cells_per_block, orientations: as in ``skimage.feature.hog``.
        chunk: patches processed together (bounds memory).
        method: ``"compiled"`` (default) or ``"numpy"``: the same descriptors, bit for bit
            (patches that are not uint8 always take the numpy path).
    Returns:
        (M, D) ``dtype`` with D = n_blocks^2 * cells_per_block^2 * orientations
        (e.g. 36 px patches, 6 px cells, 2x2 blocks, 9 bins: D = 900).
    """
    p = np.asarray(patches)
    if p.ndim == 3:
        p = p[None]
    if p.ndim != 4 or p.shape[-1] != 3 or p.shape[1] != p.shape[2]:
        raise ValueError(f"patches must have shape (M, s, s, 3), got {p.shape}")
    if method not in ("compiled", "numpy"):
        raise ValueError(f"method must be 'compiled' or 'numpy', got {method!r}")
    if p.dtype != np.uint8:
        method = "numpy"            # the tables cover the gradients of 8-bit pixels only
    shape = hog_shape(p.shape[1], pixels_per_cell, cells_per_block, orientations)
    D = int(np.prod(shape))
    out = np.empty((len(p), D), dtype=dtype)
    if method == "compiled":
        p = np.ascontiguousarray(p)
        bins = _orientation_table(int(orientations))
    for i in range(0, len(p), chunk):
        if method == "compiled":
            h = _cell_histograms_loop(p[i:i + chunk], int(pixels_per_cell), bins, _SQRT_TABLE, int(orientations))
            out[i:i + chunk] = _blocks_loop(h, int(cells_per_block), _EPS ** 2).reshape(len(h), D)
        else:
            h = _cell_histograms(p[i:i + chunk], pixels_per_cell, orientations)
            out[i:i + chunk] = _blocks(h, cells_per_block).reshape(len(h), D)
    return out


def cell_weights(vector, patch_size: int = HOG_DEFAULTS["patch_size"],
                 pixels_per_cell: int = HOG_DEFAULTS["pixels_per_cell"],
                 cells_per_block: int = HOG_DEFAULTS["cells_per_block"],
                 orientations: int = HOG_DEFAULTS["orientations"]) -> np.ndarray:
    """Fold a HOG-space vector (D,) (a descriptor or template weights) back onto cells.

    Each cell appears in up to ``cells_per_block**2`` blocks; its entries are summed.
    Returns (n_cells, n_cells, orientations).
    """
    shape = hog_shape(patch_size, pixels_per_cell, cells_per_block, orientations)
    v = np.asarray(vector, dtype=np.float64).reshape(shape)
    nb, cpb = shape[0], shape[2]
    nc = nb + cpb - 1
    cells = np.zeros((nc, nc, orientations))
    for r in range(cpb):
        for c in range(cpb):
            cells[r:r + nb, c:c + nb] += v[:, :, r, c]
    return cells


def hog_glyphs(vector, positive: bool = True, scale: int = 12, **shape_kw) -> np.ndarray:
    """Picture of a HOG vector or template: in every cell one line per orientation bin,
    drawn along the edge direction (perpendicular to the gradient) with brightness
    proportional to the (positive part of the) weight.

    Returns a float image (n_cells * scale, n_cells * scale) in [0, 1].
    """
    cells = cell_weights(vector, **shape_kw)
    if positive:
        cells = np.clip(cells, 0, None)
    else:
        cells = np.clip(-cells, 0, None)
    nc, _, o = cells.shape
    top = cells.max()
    img = np.zeros((nc * scale, nc * scale), dtype=np.float32)
    if top <= 0:
        return img
    half = scale / 2 - 0.5
    for i in range(o):
        theta = np.pi * (i + 0.5) / o          # gradient direction of the bin (y down)
        dx, dy = -np.sin(theta) * half, np.cos(theta) * half   # edge direction
        for r in range(nc):
            for c in range(nc):
                v = float(cells[r, c, i] / top)
                if v <= 0:
                    continue
                cy, cx = r * scale + scale / 2, c * scale + scale / 2
                layer = np.zeros_like(img)
                cv2.line(layer, (int(round(cx - dx)), int(round(cy - dy))),
                         (int(round(cx + dx)), int(round(cy + dy))), v, 1, cv2.LINE_AA)
                np.maximum(img, layer, out=img)
    return img
