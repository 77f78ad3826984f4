"""Shared fixtures of the engine tests: every test runs on each available Warp device; `trace` runs a
check on the engine's own state and again on what the default (compact) result file holds."""

import pytest
import warp as wp

wp.config.quiet = True
DEVICES = ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])


@pytest.fixture(params=DEVICES)
def device(request):
    return request.param


@pytest.fixture(params=["engine", "file"])
def source(request):
    """Where a check reads the run: the engine's own state, or the default result file read back."""
    return request.param


@pytest.fixture
def trace(source, tmp_path):
    """trace(sim) -> engine_scenes.Trace of ``sim`` read from ``source``."""
    from engine_scenes import Trace

    return lambda sim: Trace(sim, source, tmp_path)
