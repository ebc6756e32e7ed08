"""Real block-diagonal (modal) form of a state matrix, for fast exact time stepping.

``block_diagonal_form(A)`` returns a real, well-conditioned similarity ``T`` with
``T^-1 A T = blkdiag(A_1, ..., A_r)``: a 2x2 block per lightly coupled complex mode, a 1x1
block per real eigenvalue, and one larger block per cluster of (near-)repeated
eigenvalues, which also holds the defective ones (the six rigid-body modes of a free
airframe are twelve zero eigenvalues in 2x2 Jordan chains; no eigenvector basis exists for
them, so they are kept together rather than diagonalised). Since ``expm(A dt)`` is a power
series in ``A``, ``T^-1 expm(A dt) T`` has the same blocks: one sample of an exact ZOH
discretisation then costs sum(size_i^2) multiplications instead of n^2.

Method (Bavely & Stewart, "An algorithm for computing reducing subspaces by block
diagonalization", SIAM J. Numer. Anal. 16, 1979; the algorithm of SLICOT MB03RD / the
``bdschur`` of python-control, which needs slycot, not installed here):

1. balance ``A`` (``scipy.linalg.matrix_balance``, scaling only): the states of the
   airframe span metres, radians and pascals, and an unbalanced eigenvector basis is
   conditioned as badly as the units are apart (1.8e6 against 14 for the airframe);
2. real Schur form ``A = Z S Z^T``;
3. repeatedly: cluster the trailing part's eigenvalues (those closer than
   ``cluster_tol * max|lambda|`` to each other, transitively), reorder the first cluster
   to the top (a sorted Schur form of the trailing part) and decouple it from the rest by
   the Sylvester equation ``S_11 X - X S_22 = -S_12`` (``[[I, X], [0, I]]``);
4. check, in the balanced coordinates (``T = D T_b``): ``cond(T_b)`` below
   ``max_condition`` and the off-block part of ``T_b^-1 (D^-1 A D) T_b`` below
   ``check_tol`` relative to its largest entry; otherwise the form is refused (``None``)
   and the caller steps the dense matrix.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sl

__all__ = ["block_diagonal_form", "block_ranges"]


def _clusters(lam: np.ndarray, tol: float) -> list[np.ndarray]:
    """Index sets of eigenvalues closer than ``tol`` (transitively), conjugates together."""
    n = lam.size
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if abs(lam[i] - lam[j]) <= tol or abs(lam[i] - np.conj(lam[j])) <= tol:
                parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return [np.array(g) for g in groups.values()]


def block_diagonal_form(A: np.ndarray, cluster_tol: float = 1e-4, check_tol: float = 1e-11,
                        max_condition: float = 1e6
                        ) -> tuple[np.ndarray, np.ndarray, list[int]] | None:
    """``(T, T_inv, sizes)`` with ``T_inv A T`` block diagonal, blocks of ``sizes`` in
    order; ``None`` when the check fails (module docstring)."""
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if n == 0:
        return np.eye(0), np.eye(0), []
    _, (scale, _) = sl.matrix_balance(A, permute=False, separate=True)
    Ab = A / scale[:, None] * scale[None, :]  # D^-1 A D
    S, Z = sl.schur(Ab, output="real")
    T = Z.copy()  # the transform of the balanced matrix; D T at the end
    lam_all = np.linalg.eigvals(Ab)
    tol = cluster_tol * max(float(np.max(np.abs(lam_all))), 1e-300)
    sizes: list[int] = []
    off = 0
    while off < n:
        R = S[off:, off:]
        r = n - off
        lam = np.linalg.eigvals(R)
        groups = _clusters(lam, tol)
        if len(groups) == 1:
            sizes.append(r)
            break
        # the cluster of smallest magnitude first (the rigid-body zeros of an airframe)
        g = min(groups, key=lambda ix: float(np.min(np.abs(lam[ix]))))
        members = lam[g]

        def pick(re: float, im: float, members: np.ndarray = members) -> bool:
            return bool(np.min(np.abs(members - complex(re, im))) <= 0.5 * tol)

        R2, Z2, sdim = sl.schur(R, output="real", sort=pick)
        if sdim != g.size:
            return None  # the reordering did not keep the cluster together
        X = sl.solve_sylvester(R2[:sdim, :sdim], -R2[sdim:, sdim:], -R2[:sdim, sdim:])
        W = Z2.copy()
        W[:, sdim:] += Z2[:, :sdim] @ X  # Z2 [[I, X], [0, I]]
        T[:, off:] = T[:, off:] @ W
        S[off:, off:] = 0.0
        S[off:off + sdim, off:off + sdim] = R2[:sdim, :sdim]
        S[off + sdim:, off + sdim:] = R2[sdim:, sdim:]
        sizes.append(int(sdim))
        off += sdim
    # unit columns (a diagonal similarity: the blocks stay blocks, the basis is better
    # conditioned)
    T /= np.linalg.norm(T, axis=0)[None, :]
    if not np.isfinite(T).all() or np.linalg.cond(T) > max_condition:
        return None
    T_inv = np.linalg.inv(T)
    Am = T_inv @ Ab @ T
    mask = np.zeros((n, n), dtype=bool)
    for lo, hi in block_ranges(sizes):
        mask[lo:hi, lo:hi] = True
    if np.max(np.abs(Am[~mask]), initial=0.0) > check_tol * max(np.max(np.abs(Am)), 1e-300):
        return None
    return scale[:, None] * T, T_inv / scale[None, :], sizes


def block_ranges(sizes: list[int]) -> list[tuple[int, int]]:
    """``(start, stop)`` of each block."""
    out, lo = [], 0
    for s in sizes:
        out.append((lo, lo + s))
        lo += s
    return out
