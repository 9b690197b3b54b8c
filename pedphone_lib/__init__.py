"""pedphone_lib: the library behind the pedphone workbook.

Modules follow the paper's sections: ``data`` (III, the datasets), ``pose`` (IV-A),
``hands`` (IV-B), ``gaze`` (IV-C), ``classify`` (IV-D, IV-E), ``tracking`` (V).
"""
__version__ = "0.1.0"
