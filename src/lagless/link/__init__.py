"""Simulated communication links: impaired one-way channels and two-way links of endpoints."""

from lagless.link.channel import Channel
from lagless.link.impairments import (
    BLOCK_SIZE,
    JITTER_DISTRIBUTIONS,
    ChannelConfig,
    GilbertElliott,
)
from lagless.link.simulated import DIRECTIONS, Endpoint, SimulatedEndpoint, SimulatedLink
from lagless.link.stats import ChannelStats

__all__ = [
    "BLOCK_SIZE",
    "DIRECTIONS",
    "JITTER_DISTRIBUTIONS",
    "Channel",
    "ChannelConfig",
    "ChannelStats",
    "Endpoint",
    "GilbertElliott",
    "SimulatedEndpoint",
    "SimulatedLink",
]
