"""The one timing helper of the experiments: the warm wall time of a JAX call.

The first call compiles and is not counted; each timed call waits for its result
(``jax.block_until_ready``), so the time is the computation's, not the dispatch's.
"""

import statistics
import time
from collections.abc import Callable

import jax


def warm_time(fn: Callable, *args, repeat: int = 7, reduce: Callable = statistics.median) -> float:
    """``reduce`` (median, or ``min`` for a best time) of ``repeat`` warm calls of ``fn(*args)`` [s]."""
    jax.block_until_ready(fn(*args))
    runs = []
    for _ in range(repeat):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        runs.append(time.perf_counter() - start)
    return reduce(runs)
