"""Content keys: equal inputs give equal keys, any change of what is keyed changes them."""
from types import SimpleNamespace

import numpy as np
import pytest

from pedphone_lib import keys


def test_json_key_ignores_dict_order_and_sees_every_value():
    a = keys.json_key({"x": 1, "y": [1.0, 2.0], "t": (3, 4)})
    assert a == keys.json_key({"t": [3, 4], "y": [1.0, 2.0], "x": 1}) and len(a) == 16
    assert a != keys.json_key({"x": 1, "y": [1.0, 2.5], "t": (3, 4)})
    assert keys.json_key({"a": np.arange(3)}) == keys.json_key({"a": [0, 1, 2]})
    assert len(keys.json_key({}, length=64)) == 64


def test_array_key_is_nan_aware_and_sees_every_array():
    a = np.array([[1.0, np.nan], [3.0, 4.0]])
    assert keys.array_key(a) == keys.array_key(a.copy())
    assert keys.array_key(a) != keys.array_key(np.nan_to_num(a))          # NaN is not 0
    assert keys.array_key(a, np.zeros(2)) != keys.array_key(a)
    assert keys.array_key(np.array(["p1", "p2"])) != keys.array_key(np.array(["p1", "p3"]))


def test_dataset_key_covers_ids_fields_rows_and_image_bytes(tmp_path):
    imgs = []
    for k in range(2):
        p = tmp_path / f"{k}.jpg"
        p.write_bytes(bytes([k]) * 10)
        imgs.append(str(p))
    ds = SimpleNamespace(ids=np.array(["a", "b"]), boxes=np.ones((2, 4)), joints=np.full((2, 8, 2), np.nan),
                         joint_vis=np.zeros((2, 8)), image_paths=np.array(imgs))
    base = keys.dataset_key(ds)
    assert keys.dataset_key(ds) == base
    assert keys.dataset_key(ds, rows=[0]) != base
    other = SimpleNamespace(**{**vars(ds), "joints": np.zeros((2, 8, 2))})
    assert keys.dataset_key(other) != base
    assert keys.dataset_key(other, fields=("boxes",)) == keys.dataset_key(ds, fields=("boxes",))
    no_images = keys.dataset_key(ds, images=False)
    (tmp_path / "1.jpg").write_bytes(b"changed")
    assert keys.dataset_key(ds) != base
    assert keys.dataset_key(ds, images=False) == no_images        # images=False reads no file


def test_photo_and_images_keys(tmp_path):
    img = np.arange(24, dtype=np.uint8).reshape(2, 4, 3)
    assert keys.photo_key(img) == keys.photo_key(img.copy()) != keys.photo_key(img[:, :2])
    assert keys.images_key([img, img]) != keys.images_key([img])
    f = tmp_path / "p.jpg"
    f.write_bytes(b"abc")
    assert keys.photo_key(f) == keys.photo_key(str(f)) != keys.photo_key(img)
    with pytest.raises(FileNotFoundError, match="missing.jpg does not exist"):
        keys.photo_key(tmp_path / "missing.jpg")


def test_source_key_follows_the_code_not_its_line_endings(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "sub" / "a.py").write_bytes(b"x = 1\ny = 2\n")
    (pkg / "b.py").write_bytes(b"z = 3\n")
    (pkg / "sub" / "notes.txt").write_text("not code")
    k = keys.source_key(pkg, ["sub", "b"])
    assert k == keys.source_key(pkg, ["b", "sub", "b"]) and len(k) == 16      # order and repeats aside
    (pkg / "sub" / "a.py").write_bytes(b"x = 1\r\ny = 2\r\n")                   # a Windows checkout
    assert keys.source_key(pkg, ["sub", "b"]) == k
    (pkg / "sub" / "notes.txt").write_text("edited")                           # not a module
    assert keys.source_key(pkg, ["sub", "b"]) == k
    (pkg / "sub" / "a.py").write_bytes(b"x = 1\ny = 3\n")                       # an edit
    assert keys.source_key(pkg, ["sub", "b"]) != k
    (pkg / "sub" / "c.py").write_bytes(b"")                                     # a new module
    assert keys.source_key(pkg, ["sub"]) != keys.source_key(pkg, ["sub.a"])
    assert keys.source_key(pkg, ["b"]) != keys.source_key(pkg, ["sub"])
    with pytest.raises(ValueError, match="'nothing'"):
        keys.source_key(pkg, ["nothing"])


def test_code_key_reads_the_workbooks_own_modules():
    k = keys.code_key("hands", "baseline")
    assert k == keys.source_key(keys.PACKAGE_ROOT, ["hands", "baseline"])
    assert k != keys.code_key("hands") != keys.code_key("realphoto.landmark_cues")
    with pytest.raises(ValueError, match="not_a_module"):
        keys.code_key("not_a_module")
