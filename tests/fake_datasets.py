"""A small hand-made dataset record, its image and a writer, shared by the format tests."""
import numpy as np

from pedphone_lib.data import DatasetWriter, make_record


def _record(i=0, **over):
    joints = np.array([[50, 30], [50, 50], [40, 55], [36, 80], [38, 100], [60, 55], [64, 80], [62, 100]], float)
    rec = make_record(id=f"p{i:03d}", image=f"images/p{i:03d}.png", image_size=(100, 200), box=(20, 10, 60, 180),
                      joints=joints, joint_vis=[2] * 8, hands=[[38, 108], [62, 108]], hand_vis=[2, 1],
                      objects=["cellphone", "none"], activity=1, gaze_target=[40, 105], viewpoint=10.0, split="train",
                      meta={"note": "test"})
    rec.update(over)
    return rec


def _img():
    return (np.arange(200 * 100 * 3) % 251).astype(np.uint8).reshape(200, 100, 3)


def _write(root, records, kind="singles", manifest=None, overwrite=False):
    with DatasetWriter(root, kind, manifest, overwrite=overwrite) as w:
        for r in records:
            w.add(r, _img())
    return root
