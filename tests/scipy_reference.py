"""Independent references the tests share, built on SciPy rather than on tmrac."""

import numpy as np
from scipy.linalg import expm


def zoh(A, b, h):
    """(Phi, Gamma) of x' = A x + b u with u held over h: one exponential of [[A, b], [0, 0]] h."""
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = A * h, b * h
    E = expm(M)
    return E[:n, :n], E[:n, n]
