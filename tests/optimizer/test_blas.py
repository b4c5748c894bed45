import scipy.linalg  # noqa: F401  (loads SciPy's BLAS too)
from graspbo_optimizer.blas import blas_threads
from threadpoolctl import threadpool_info


def blas_counts() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_blas_threads_limits_inside_and_restores_after() -> None:
    assert blas_counts(), "no BLAS library found"
    with blas_threads(2):
        outer = blas_counts()
        assert set(outer) == {2}
        with blas_threads(1):
            assert set(blas_counts()) == {1}
        assert blas_counts() == outer
