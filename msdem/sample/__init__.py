"""Atomic-sample engine: batched relaxation of periodic samples and their stress (eq. 7–9)."""

from msdem.sample.backend import SampleBackend
from msdem.sample.engine import SampleBatch

__all__ = ["SampleBackend", "SampleBatch"]
