"""BLAS thread limits for the package's own small-matrix work.

Every hot path of this package (eigen-solves of 2(N+1)(S+1)-sized state matrices in the
map sweep and the simulator, small products in the monitor) is faster on one BLAS thread
than on the default pool: the matrices are far too small to split, and the pool's threads
spin and contend for the cores (measured on a 2-core machine: ``benchmarks/bench_threads.py``
prints the figures, e.g. the default map 4.4 s wall / 7.8 s CPU with the default pool
against 2.7 s / 2.6 s on one thread).

Two mechanisms, because a limit set with threadpoolctl only reaches the BLAS libraries
already loaded (numpy and scipy each bring their own OpenBLAS) and an environment variable
only reaches those loaded after it is set:

- :func:`limit_process` for the package's own entry points (the CLI, the node, the
  recorder, the dashboard): sets the thread variables (unless the user set them) so that
  libraries loaded later and child processes start with the limit, and limits the libraries
  already loaded. It is meant for processes the package owns.
- :func:`blas_limited`, a decorator for library entry points (map computation, simulator,
  replay, monitor updates): the limit holds only while the call runs (for a generator, while
  it computes its next item) and the caller's own settings are back when it returns.

``DISK_FLUTTER_BLAS_THREADS`` (a whole number >= 1) changes the count for both.

threadpoolctl is the library scikit-learn and numpy's own docs point to for this; we add
only the nesting counter (a limit is entered once per outermost call, about 40 us) and the
generator handling.
"""

from __future__ import annotations

import functools
import inspect
import os
import threading
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager
from typing import Any, TypeVar

from .errors import ConfigError

ENV_VARIABLE = "DISK_FLUTTER_BLAS_THREADS"
#: The variables BLAS/OpenMP libraries read when they load.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

F = TypeVar("F", bound=Callable[..., Any])

_controller: Any = None
_controller_lock = threading.Lock()
_depth = 0  # contexts entered and not left, over all threads
_limiter: Any = None
_depth_lock = threading.Lock()


def blas_threads() -> int:
    """The BLAS thread count the package uses for its own work (default 1).

    Raises
    ------
    ConfigError
        If ``DISK_FLUTTER_BLAS_THREADS`` is set and is not a whole number >= 1.
    """
    text = os.environ.get(ENV_VARIABLE, "").strip()
    if not text:
        return 1
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise ConfigError(ENV_VARIABLE, text, "must be a whole number >= 1")
    return value


def _get_controller() -> Any:
    """One threadpoolctl controller for the process, made after numpy and scipy loaded
    their BLAS (so both libraries are in it)."""
    global _controller
    with _controller_lock:
        if _controller is None:
            import numpy.linalg  # noqa: F401  (loads numpy's OpenBLAS)
            import scipy.linalg  # noqa: F401  (loads scipy's OpenBLAS)
            from threadpoolctl import ThreadpoolController

            _controller = ThreadpoolController()
        return _controller


def limited() -> AbstractContextManager[Any]:
    """A context in which the package's BLAS libraries use :func:`blas_threads` threads.

    The BLAS thread count is one setting for the whole process, so the contexts of all
    threads share one counter: the first to enter sets the limit, the last to leave restores
    what was there before. Nested use costs a lock and a counter.
    """
    return _Limit()


class _Limit:
    def __enter__(self) -> _Limit:
        global _depth, _limiter
        with _depth_lock:
            if _depth == 0:
                _limiter = _get_controller().limit(limits=blas_threads(), user_api="blas")
            _depth += 1
        return self

    def __exit__(self, *exc: object) -> None:
        global _depth, _limiter
        with _depth_lock:
            _depth -= 1
            if _depth == 0 and _limiter is not None:
                _limiter.restore_original_limits()
                _limiter = None


def blas_limited(func: F) -> F:
    """Decorator: run ``func`` under :func:`limited`; the caller's limits are back on return.

    A generator function is limited while it computes each item, not while the caller
    handles it.
    """
    if inspect.isgeneratorfunction(func):

        @functools.wraps(func)
        def gen_wrapper(*args: Any, **kwargs: Any) -> Iterator[Any]:
            with limited():
                gen = func(*args, **kwargs)
            while True:
                with limited():
                    try:
                        item = next(gen)
                    except StopIteration as stop:
                        return stop.value
                yield item

        return gen_wrapper  # type: ignore[return-value]

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with limited():
            return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def limit_process() -> None:
    """Limit BLAS/OpenMP threads for the rest of this process and its children.

    For the package's own entry points only (it changes the process, not one call). Thread
    variables the user set are left as they are for child processes; the libraries already
    loaded in this process get :func:`blas_threads` threads.
    """
    n = blas_threads()
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, str(n))
    _get_controller().limit(limits=n, user_api="blas")
