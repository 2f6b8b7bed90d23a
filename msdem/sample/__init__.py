"""Atomic-sample engine: batched relaxation of periodic samples and their stress (eq. 7–9).

The names load on first use (PEP 562), so that `msdem --help` and the other commands' parsers do
not import numba through msdem.sample.cli."""

__all__ = ["SampleBackend", "SampleBatch"]


def __getattr__(name):
    if name == "SampleBackend":
        from msdem.sample.backend import SampleBackend

        return SampleBackend
    if name == "SampleBatch":
        from msdem.sample.engine import SampleBatch

        return SampleBatch
    raise AttributeError(f"module 'msdem.sample' has no attribute {name!r}")
