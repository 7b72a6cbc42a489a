"""The tests run softsim's numerics as its command does, on one BLAS thread
(:mod:`softsim.blas_threads`; the solver's own scope is tested in test_blas_threads.py)."""

from softsim.blas_threads import one_blas_thread

one_blas_thread()
