"""Articulated upper-body pose (paper IV-A): a Convolutional Pose Machine in torch.

- :mod:`.cpm` the network (trunk, T belief-map stages, centre map);
- :mod:`.heatmaps` crop geometry, Gaussian targets, sub-pixel peak decoding, ``heatmap_lookup``;
- :mod:`.augment` context crops and scale / rotation / flip / colour augmentation;
- :mod:`.settings` ``SETTINGS`` per profile, ``resolve_settings``, the network config, the device;
- :mod:`.crops` network-input crops of person boxes and image loading;
- :mod:`.train` the training loop with a loss at every stage;
- :mod:`.checkpoint` the checkpoint file;
- :mod:`.estimator` ``PoseEstimator`` (``load`` / ``save`` / ``fit`` / ``predict``);
- :mod:`.stage` the notebook-01 pipeline: pre-train, fine-tune, cached checkpoints, estimates files.
"""
from .cpm import CPM, STRIDE
from .estimator import PoseEstimator
from .heatmaps import decode_peaks, heatmap_lookup, render_targets
from .settings import SETTINGS, resolve_settings
from .train import PoseSamples, cpm_loss, prepare_samples, train_cpm
from .stage import finetune, load_estimates, pretrain, write_estimates

__all__ = ["CPM", "STRIDE", "PoseEstimator", "PoseSamples", "SETTINGS", "cpm_loss", "decode_peaks",
           "finetune", "heatmap_lookup", "load_estimates", "prepare_samples", "pretrain", "render_targets",
           "resolve_settings", "train_cpm", "write_estimates"]
