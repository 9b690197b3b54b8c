"""Batched HOG: template shape, agreement with skimage, the compiled path against the numpy
reference, weight pictures."""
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
    ref = np.stack([hog(x, 9, (6, 6), (2, 2), block_norm="L2-Hys", channel_axis=-1) for x in p])
    for method in ("compiled", "numpy"):
        np.testing.assert_allclose(hog_features(p, dtype=np.float64, method=method), ref, atol=1e-6)


@pytest.mark.parametrize("size,ppc,cpb,o", [(36, 6, 2, 9), (38, 6, 2, 9), (40, 8, 3, 12), (24, 4, 2, 6)])
def test_compiled_hog_is_bit_identical_to_the_numpy_reference(size, ppc, cpb, o):
    rng = np.random.default_rng(size + o)
    p = rng.integers(0, 256, (40, size, size, 3), dtype=np.uint8)
    p[:8] = p[:8] // 64 * 64                 # ties between channels and exactly diagonal gradients
    p[8] = 0                                 # a flat patch: every block's norm is the epsilon
    p[9] = np.arange(size, dtype=np.uint8)[:, None, None] * 7    # a vertical ramp
    p[10, :, :, 1] = 255                     # one saturated channel
    for dtype in (np.float32, np.float64):
        a = hog_features(p, ppc, cpb, o, dtype=dtype, method="compiled")
        b = hog_features(p, ppc, cpb, o, dtype=dtype, method="numpy")
        assert a.tobytes() == b.tobytes()
    # chunks of the batch are independent
    assert hog_features(p, ppc, cpb, o, chunk=7).tobytes() == hog_features(p, ppc, cpb, o).tobytes()


def test_hog_method_and_dtype_handling():
    p = np.random.default_rng(3).integers(0, 256, (2, 36, 36, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match="method"):
        hog_features(p, method="fast")
    # float patches take the reference path (the compiled tables cover 8-bit gradients only)
    np.testing.assert_array_equal(hog_features(p.astype(np.float32)), hog_features(p))


def test_cell_weights_and_glyphs():
    f = hog_features(np.random.default_rng(1).integers(0, 256, (1, 36, 36, 3), dtype=np.uint8))[0]
    cells = cell_weights(f)
    assert cells.shape == (6, 6, 9) and (cells >= 0).all()
    g = hog_glyphs(f, scale=10)
    assert g.shape == (60, 60) and 0 < g.max() <= 1
    assert hog_glyphs(np.zeros_like(f)).max() == 0
