"""Batched HOG: template shape, agreement with skimage, weight pictures."""
import numpy as np
import pytest
from skimage.feature import hog

from pedphone_lib.hands.hog import HOG_DEFAULTS, cell_weights, hog_dim, hog_features, hog_glyphs


def test_hog_template_shape():
    s, ppc, cpb, o = (HOG_DEFAULTS[k] for k in ("patch_size", "pixels_per_cell", "cells_per_block", "orientations"))
    nb = s // ppc - cpb + 1
    f = hog_features(np.zeros((3, s, s, 3), np.uint8))
    assert f.shape == (3, nb * nb * cpb * cpb * o) == (3, hog_dim())
    assert f.dtype == np.float32
    assert hog_features(np.zeros((s, s, 3), np.uint8)).shape == (1, hog_dim())
    with pytest.raises(ValueError, match="shape"):
        hog_features(np.zeros((2, 36, 30, 3), np.uint8))


@pytest.mark.parametrize("size", [36, 40])
def test_batched_hog_equals_skimage(size):
    rng = np.random.default_rng(0)
    p = rng.integers(0, 256, (4, size, size, 3), dtype=np.uint8)
    p[2] = np.linspace(0, 255, size)[None, :, None].astype(np.uint8)        # one orientation only
    p[3] = np.clip(rng.normal(120, 30, (size, size, 3)), 0, 255).astype(np.uint8)
    ours = hog_features(p, dtype=np.float64)
    ref = np.stack([hog(x, 9, (6, 6), (2, 2), block_norm="L2-Hys", channel_axis=-1) for x in p])
    np.testing.assert_allclose(ours, ref, atol=1e-6)


def test_cell_weights_and_glyphs():
    f = hog_features(np.random.default_rng(1).integers(0, 256, (1, 36, 36, 3), dtype=np.uint8))[0]
    cells = cell_weights(f)
    assert cells.shape == (6, 6, 9) and (cells >= 0).all()
    g = hog_glyphs(f, scale=10)
    assert g.shape == (60, 60) and 0 < g.max() <= 1
    assert hog_glyphs(np.zeros_like(f)).max() == 0
