"""Test-session set-up: `make test` runs the suite on two xdist workers (one per core), each
with BLAS/OpenMP pinned to one thread so that the workers do not fight for the two cores."""

from __future__ import annotations

import os

if os.environ.get("PYTEST_XDIST_WORKER"):
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
