"""Cell-free massive MIMO radio engine (Section II): A2G channels, MMSE estimation, L-MMSE precoding
and the Monte Carlo UatF downlink SE.

    stats = channel_statistics(uav_pos (M,3), ue_pos (K,3), params, realizations, rng)
    se = downlink_se(stats, rho (M,K))            # cheap: any rho on the same statistics
"""

from lere.radio.correlation import local_scattering, steering_vector
from lere.radio.downlink import (
    RHO_TOLERANCE,
    ChannelStats,
    DownlinkTerms,
    channel_statistics,
    channel_statistics_batch,
    downlink_se,
    downlink_terms,
)
from lere.radio.estimation import estimator_matrices
from lere.radio.geometry import geometry, large_scale_fading, los_probability, rician_factor
from lere.radio.pilots import assign_pilots
from lere.radio.precoding import PRECODERS

__all__ = [
    "ChannelStats", "DownlinkTerms", "channel_statistics", "channel_statistics_batch", "downlink_se",
    "downlink_terms", "RHO_TOLERANCE", "PRECODERS", "geometry", "los_probability", "rician_factor",
    "large_scale_fading", "steering_vector", "local_scattering", "assign_pilots", "estimator_matrices",
]
