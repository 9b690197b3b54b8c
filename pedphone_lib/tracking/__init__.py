"""Pose tracking and sequential activity classification (paper section V).

``gpdm`` the Gaussian Process Dynamical Model; ``particle_filter`` the GPDM particle
filter driven by pose-network heatmaps; ``models`` the bank of GPDMs (one per activity
and viewpoint) and the Table V experiment; ``cmu_gait`` the real-gait check on the CMU
walks; ``sequential`` per-frame activity with the tracker and the cached hand evidence.
"""
from .gpdm import GPDM, GPDMError
from .particle_filter import GPDMParticleFilter, Measurement, simulate_measurements, track_sequence

__all__ = ["GPDM", "GPDMError", "GPDMParticleFilter", "Measurement", "simulate_measurements", "track_sequence"]
