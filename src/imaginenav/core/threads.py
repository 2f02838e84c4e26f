"""The environment variables that set how many threads the native libraries start.

Read by OpenMP (torch), MKL, OpenBLAS, Mesa's llvmpipe, numexpr and Accelerate when they load, so
whoever limits threads (eval's workers, the benchmarks) sets them before importing numpy. Imports
nothing.
"""

__all__ = ["THREAD_ENV_VARS"]

THREAD_ENV_VARS = (
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "LP_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
)
"""Thread-count variables read by OpenMP (torch), MKL, OpenBLAS, Mesa llvmpipe, numexpr, Accelerate."""
