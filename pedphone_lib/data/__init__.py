"""Datasets (paper section III): the on-disk format, the synthetic generator, real data."""
from .schema import DatasetError, DatasetWriter, PedestrianSet, load_dataset, make_record, read_image

__all__ = ["DatasetError", "DatasetWriter", "PedestrianSet", "load_dataset", "make_record", "read_image"]
