"""The iCAT task-priority solver (Simetti & Casalino 2016): one level's math and a hierarchy.

Plain numpy, no knowledge of what any task means: a level is an activation ``A``
(diagonal, given as its m entries or as an m x m matrix), a Jacobian ``J`` (m x n) and a
reference ``xdot`` (m). Units are the task's: ``J ydot`` and ``xdot`` share them.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from controllers import jit

DEFAULT_LAMBDA = 1e-4
"""Peak damping added to a vanishing squared singular value (course default)."""
DEFAULT_THRESHOLD = 0.01
"""Singular values below this are damped (course default)."""
DEFAULT_ETA = 10.0
"""Weight of the ``(I - Q)`` regularisation that keeps higher levels' space untouched."""


def reg_pinv(M: np.ndarray, lam: float = DEFAULT_LAMBDA, threshold: float = DEFAULT_THRESHOLD) -> np.ndarray:
    """Regularized pseudo-inverse of ``M`` (k x l), returned as l x k.

    Singular values ``s >= threshold`` are inverted exactly; below, ``1/s`` becomes
    ``s / (s^2 + p)`` with ``p = lam (1 + cos(pi s / threshold)) / 2``, a bell that reaches
    ``lam`` at ``s = 0``. The result is continuous in ``M`` and bounded in norm (with the
    defaults, ``lam = threshold^2``: by ``(1 + sqrt(2)) / (2 threshold)``, about 121; the
    maximum is about 109.5 near ``s = 0.84 threshold``); ``M = 0`` gives 0.
    """
    M = np.asarray(M, dtype=float)
    if M.size == 0:
        return np.zeros(M.shape[::-1])
    return reg_pinv_of_svd(*np.linalg.svd(M, full_matrices=False), lam, threshold)


def reg_pinv_of_svd(
    U: np.ndarray,
    s: np.ndarray,
    Vt: np.ndarray,
    lam: float = DEFAULT_LAMBDA,
    threshold: float = DEFAULT_THRESHOLD,
) -> np.ndarray:
    """:func:`reg_pinv` of ``M = U diag(s) Vt`` from its thin SVD (for callers that need the SVD
    for something else too)."""
    p = np.where(s < threshold, lam * 0.5 * (1.0 + np.cos(np.pi * s / threshold)), 0.0)
    denom = s * s + p
    # s = 0 with lam = 0 would divide 0 by 0: such a direction is simply not inverted.
    s_plus = np.divide(s, denom, out=np.zeros_like(s), where=denom > 0.0)
    return (Vt.T * s_plus) @ U.T


try:  # numpy's eigh without its Python-side checks: ~10 us less per 14 x 14 call
    from numpy.linalg._umath_linalg import eigh_lo as _eigh
except ImportError:  # pragma: no cover - other numpy layouts
    _eigh = np.linalg.eigh


def _damped_inverse(w: np.ndarray, lam: float, threshold: float) -> np.ndarray:
    """RegPinv's inverse ``s / (s^2 + p(s))`` of each eigenvalue ``w`` of a PSD matrix (clamped >= 0)."""
    s = np.maximum(w, 0.0)
    # The bell vanishes at s = threshold: clamping s there gives p = 0 above it, no branch.
    p = (0.5 * lam) * (1.0 + np.cos((np.pi / threshold) * np.minimum(s, threshold)))
    denom = s * s + p
    if lam > 0.0:
        return s / denom
    return np.divide(s, denom, out=np.zeros_like(s), where=denom > 0.0)


def _reg_pinv_psd(M: np.ndarray, lam: float, threshold: float) -> np.ndarray:
    """``reg_pinv`` of a symmetric positive semi-definite ``M``: its SVD is its eigen-
    decomposition, which ``eigh`` computes several times faster than ``svd``."""
    w, V = _eigh(M)
    return (V * _damped_inverse(w, lam, threshold)) @ V.T


_IDENTITIES: dict[int, np.ndarray] = {}


def identity(n: int) -> np.ndarray:
    """A shared, read-only n x n identity (allocated once per size)."""
    eye = _IDENTITIES.get(n)
    if eye is None:
        eye = np.eye(n)
        eye.setflags(write=False)
        _IDENTITIES[n] = eye
    return eye


def _activation_vector(A: np.ndarray, m: int) -> np.ndarray:
    a = np.asarray(A, dtype=float)
    if a.ndim == 2:
        a = np.diagonal(a)
    if a.shape != (m,):
        raise ValueError(f"activation has shape {np.shape(A)}, expected ({m},) or ({m}, {m})")
    return a


def _p2(X: np.ndarray, a: np.ndarray, lam: float, threshold: float) -> np.ndarray:
    """``P2 = X^{#,A,I} = RegPinv(X^T A X) X^T A A`` (n x m).

    With ``B = A^(1/2) X``, ``X^T A X = B^T B`` shares its non-zero eigenvalues with the m x m
    ``B B^T = U diag(s) U^T`` (eigenvectors ``B^T U_i / sqrt(s_i)``), and RegPinv's inverse is 0
    at 0, so ``P2 = B^T U diag(f(s)) U^T A^(3/2)`` with ``f`` RegPinv's inverse of an eigenvalue:
    one m x m eigendecomposition instead of an n x n one when the level has fewer rows.
    """
    m, n = X.shape
    if m < n:
        r = np.sqrt(a)
        B = X * r[:, None]
        w, U = _eigh(B @ B.T)
        return (B.T @ (U * _damped_inverse(w, lam, threshold))) @ (U.T * (a * r))
    XtA = X.T * a
    return _reg_pinv_psd(XtA @ X, lam, threshold) @ (XtA * a)


def _p1(X: np.ndarray, a: np.ndarray, R: np.ndarray, lam: float, threshold: float, eta: float) -> np.ndarray:
    """``P1 = X^{#,A,Q} = RegPinv(X^T A X + eta R^T R) X^T A A`` with ``R = I - Q`` (n x m)."""
    XtA = X.T * a
    return _reg_pinv_psd(XtA @ X + eta * (R.T @ R), lam, threshold) @ (XtA * a)


def _regularisation(Q: np.ndarray) -> np.ndarray | None:
    """``R = I - Q``, or None when ``Q = I`` (nothing above: the ``eta`` term vanishes, P1 = P2)."""
    eye = identity(Q.shape[0])
    if Q is eye:
        return None
    R = eye - Q
    return R if R.any() else None


def icat_level(
    A: np.ndarray,
    J: np.ndarray,
    Q: np.ndarray,
    rho: np.ndarray,
    xdot: np.ndarray,
    lam: float = DEFAULT_LAMBDA,
    threshold: float = DEFAULT_THRESHOLD,
    eta: float = DEFAULT_ETA,
) -> tuple[np.ndarray, np.ndarray]:
    """One priority level of iCAT: returns the updated ``(Q, rho)``.

    ``A``: activation (m entries in [0, 1], or m x m diagonal); ``J``: m x n; ``Q``: n x n
    projector of the levels above; ``rho``: n, the command so far; ``xdot``: m reference.
    A row of zero activation adds nothing to ``X^T A X`` and is zeroed by the last ``A`` of
    ``X^T A A``, so it is dropped; a level of zero activations returns ``Q`` and ``rho`` as given.
    """
    J = np.atleast_2d(np.asarray(J, dtype=float))
    m, n = J.shape
    a = _activation_vector(A, m)
    xdot = np.asarray(xdot, dtype=float).reshape(m)
    active = a != 0.0
    if not active.all():
        if not active.any():
            return Q, rho
        a, J, xdot = a[active], J[active], xdot[active]
    X = J @ Q
    P2 = _p2(X, a, lam, threshold)
    R = _regularisation(Q)
    P1 = P2 if R is None else _p1(X, a, R, lam, threshold, eta)
    # rho + Q P2 W (xdot - J rho) with W = X P1, evaluated right to left on vectors.
    rho_new = rho + Q @ (P2 @ (X @ (P1 @ (xdot - J @ rho))))
    Q_new = Q - Q @ (P2 @ X)
    return Q_new, rho_new


def residual_damping(
    Q: np.ndarray,
    rho: np.ndarray,
    lam: float = DEFAULT_LAMBDA,
    threshold: float = DEFAULT_THRESHOLD,
    eta: float = DEFAULT_ETA,
) -> np.ndarray:
    """The last level (``A = I``, ``J = I``, ``xdot = 0``): returns the command ``ydot`` (n).

    Here ``X = Q`` and ``X^T A A = Q^T``, so ``rho - Q P2 Q P1 rho`` needs only matrix-vector
    products besides the two pseudo-inverses; ``Q`` after this level is never needed.
    """
    if not rho.any():  # no level asked for anything: the command is exactly zero
        return np.zeros_like(rho)
    M = Q.T @ Q
    Rp2 = _reg_pinv_psd(M, lam, threshold)
    R = _regularisation(Q)
    Rp1 = Rp2 if R is None else _reg_pinv_psd(M + eta * (R.T @ R), lam, threshold)
    return rho - Q @ (Rp2 @ (Q.T @ (Q @ (Rp1 @ (Q.T @ rho)))))


def _solve_numpy(levels, n: int, lam: float, threshold: float, eta: float) -> np.ndarray:
    """The hierarchy level by level in numpy (the path without numba)."""
    Q = identity(n)
    rho = np.zeros(n)
    for A, J, xdot in levels:
        Q, rho = icat_level(A, J, Q, rho, xdot, lam, threshold, eta)
    return residual_damping(Q, rho, lam, threshold, eta)


COMPILED = jit.COMPILED
"""Whether ``solve`` runs the compiled kernel (numba); ``TPIK_LAB_NO_NUMBA=1`` turns it off."""

if COMPILED:
    # The same operations as the numpy path, in the same order, as one compiled call per
    # hierarchy: numpy's per-call overhead (about 1 us for each of ~25 calls per level) is most
    # of a level's time at these sizes. cache=True keeps the machine code between processes.
    _jit = jit.jit

    # Products written out: at these sizes (n <= 14) BLAS's per-call cost (~0.3 us) is most of a
    # product's time, and the kernel does ~20 per level.
    @_jit
    def _mm(A, B):  # pragma: no cover - compiled
        m, k = A.shape
        n = B.shape[1]
        C = np.zeros((m, n))
        for i in range(m):
            for p in range(k):
                aip = A[i, p]
                for j in range(n):
                    C[i, j] += aip * B[p, j]
        return C

    @_jit
    def _mv(A, x):  # pragma: no cover - compiled
        m, k = A.shape
        y = np.zeros(m)
        for i in range(m):
            t = 0.0
            for p in range(k):
                t += A[i, p] * x[p]
            y[i] = t
        return y

    @_jit
    def _dot(u, v):  # pragma: no cover - compiled
        t = 0.0
        for i in range(u.shape[0]):
            t += u[i] * v[i]
        return t

    # Element-wise helpers, written out: numba compiles each array expression (``A - B``,
    # ``X * a``, ``R.any()``) into its own broadcasting loop, about three times the compile time
    # of these loops, for the same operations on each element in the same order (same bits).
    @_jit
    def _add_scaled_nb(A, s, B):  # pragma: no cover - compiled
        """``A + s * B`` (m x n); ``s = -1`` gives exactly ``A - B`` (negation is exact)."""
        m, n = A.shape
        C = np.empty((m, n))
        for i in range(m):
            for j in range(n):
                C[i, j] = A[i, j] + s * B[i, j]
        return C

    @_jit
    def _scale_cols_nb(A, c):  # pragma: no cover - compiled
        """``A * c``: column ``j`` of ``A`` (m x n) times ``c[j]``."""
        m, n = A.shape
        C = np.empty((m, n))
        for i in range(m):
            for j in range(n):
                C[i, j] = A[i, j] * c[j]
        return C

    @_jit
    def _scale_rows_nb(A, r):  # pragma: no cover - compiled
        """``A * r[:, None]``: row ``i`` of ``A`` (m x n) times ``r[i]``."""
        m, n = A.shape
        C = np.empty((m, n))
        for i in range(m):
            for j in range(n):
                C[i, j] = A[i, j] * r[i]
        return C

    @_jit
    def _nonzero_nb(A):  # pragma: no cover - compiled
        """``A.any()`` of a matrix (NaN counts as non-zero, as in numpy)."""
        m, n = A.shape
        for i in range(m):
            for j in range(n):
                if A[i, j] != 0.0:
                    return True
        return False

    @_jit
    def _vadd_nb(x, s, y):  # pragma: no cover - compiled
        """``x + s * y`` of vectors (``s`` = 1 or -1: exactly ``x + y`` or ``x - y``)."""
        z = np.empty(x.shape[0])
        for i in range(x.shape[0]):
            z[i] = x[i] + s * y[i]
        return z

    @_jit
    def _vmul_nb(x, y):  # pragma: no cover - compiled
        """``x * y`` of vectors."""
        z = np.empty(x.shape[0])
        for i in range(x.shape[0]):
            z[i] = x[i] * y[i]
        return z

    @_jit
    def _vnonzero_nb(x):  # pragma: no cover - compiled
        """``x.any()`` of a vector."""
        for i in range(x.shape[0]):
            if x[i] != 0.0:
                return True
        return False

    @_jit
    def _eye_nb(n):  # pragma: no cover - compiled
        """``np.eye(n)``."""
        eye = np.zeros((n, n))
        for i in range(n):
            eye[i, i] = 1.0
        return eye

    @_jit
    def _damped_inverse_nb(w, lam, threshold):  # pragma: no cover - compiled
        f = np.empty(w.shape[0])
        c = np.pi / threshold
        for i in range(w.shape[0]):
            s = max(w[i], 0.0)
            denom = s * s + (0.5 * lam) * (1.0 + np.cos(c * min(s, threshold)))
            f[i] = s / denom if (lam > 0.0 or denom > 0.0) else 0.0
        return f

    @_jit
    def _cholesky_nb(M, shift):  # pragma: no cover - compiled
        """Lower Cholesky factor of ``M - shift I``, or a 0 x 0 array if that is not positive definite."""
        n = M.shape[0]
        L = np.zeros((n, n))
        for j in range(n):
            d = M[j, j] - shift
            for k in range(j):
                d -= L[j, k] * L[j, k]
            if not d > 0.0:  # also false for NaN
                return np.zeros((0, 0))
            d = np.sqrt(d)
            L[j, j] = d
            for i in range(j + 1, n):
                t = M[i, j]
                for k in range(j):
                    t -= L[i, k] * L[j, k]
                L[i, j] = t / d
        return L

    @_jit
    def _cholesky_inverse_nb(L):  # pragma: no cover - compiled
        """``(L L^T)^-1`` from the lower factor ``L``: two triangular solves against ``I``."""
        n = L.shape[0]
        Y = np.zeros((n, n))  # Y = L^-1, lower triangular
        for c in range(n):
            Y[c, c] = 1.0 / L[c, c]
            for i in range(c + 1, n):
                t = 0.0
                for k in range(c, i):
                    t -= L[i, k] * Y[k, c]
                Y[i, c] = t / L[i, i]
        return _mm(Y.T, Y)

    @_jit
    def _reg_pinv_psd_nb(M, lam, threshold):  # pragma: no cover - compiled
        # Every eigenvalue >= threshold: RegPinv inverts each exactly (the bell is 0 there), so it
        # is the inverse, which a Cholesky factor gives ~10x faster than an eigendecomposition.
        # M - threshold I positive definite is that test; the bell's value and slope vanish at
        # the threshold, so the two branches agree to rounding at the boundary.
        if M.shape[0] > 0 and _cholesky_nb(M, threshold).shape[0] > 0:
            return _cholesky_inverse_nb(_cholesky_nb(M, 0.0))
        w, V = np.linalg.eigh(M)
        return _mm(_scale_cols_nb(V, _damped_inverse_nb(w, lam, threshold)), V.T)

    @_jit
    def _peak_nb(x):  # pragma: no cover - compiled
        """``np.max(np.abs(x))`` (NaN if any entry is NaN), written out: see :func:`_gather_nb`."""
        peak = 0.0
        for c in range(x.shape[0]):
            e = abs(x[c])
            if e != e:
                return e
            if e > peak:
                peak = e
        return peak

    @_jit
    def _gather_nb(a_all, J_all, x_all, idx):  # pragma: no cover - compiled
        """The rows ``idx`` of ``a_all``, ``J_all``, ``x_all``, copied by loops: numba's fancy indexing
        and array slice assignment each compile a shape-formatting error path (strings), about a
        quarter of the kernel's compile time, for copies that cannot mismatch here."""
        m, n = idx.shape[0], J_all.shape[1]
        a = np.empty(m)
        J = np.empty((m, n))
        x = np.empty(m)
        for r in range(m):
            i = idx[r]
            a[r] = a_all[i]
            x[r] = x_all[i]
            for c in range(n):
                J[r, c] = J_all[i, c]
        return a, J, x

    @_jit
    def _extend_basis_nb(Z, k, X):  # pragma: no cover - compiled
        """Append to the orthonormal rows ``Z[:k]`` unit directions until their span holds every row
        of ``X`` (to rounding); returns the new count. A row (nearly) in the span is projected out
        again after normalizing its remainder, so what is appended is orthogonal to rounding; an
        extra direction is harmless (it only adds zero eigenvalues), a missing one is not."""
        n = Z.shape[1]
        v = np.empty(n)
        for i in range(X.shape[0]):
            if k >= n:
                return k
            # Scaled by its largest entry first: a row's squared norm can underflow (rows of J Q
            # in directions the levels above took are ~1e-160 and below).
            peak = _peak_nb(X[i])
            if not peak > 0.0:
                continue
            for c in range(n):
                v[c] = X[i, c] / peak
            scale = 1.0 / np.sqrt(_dot(v, v))
            for c in range(n):
                v[c] *= scale
            # Project out the span; a remainder below half the input is renormalized and projected
            # again (each pass cuts what lies outside by at least half). A row whose remainder stays
            # inside after four passes lies in the span to ~1e-16^2: it adds nothing.
            for _ in range(4):
                for j in range(k):
                    d = 0.0
                    for c in range(n):
                        d += Z[j, c] * v[c]
                    for c in range(n):
                        v[c] -= d * Z[j, c]
                norm_v = np.sqrt(_dot(v, v))
                if not norm_v > 0.0:
                    break
                for c in range(n):
                    v[c] /= norm_v
                if norm_v > 0.5:
                    for c in range(n):
                        Z[k, c] = v[c]
                    k += 1
                    break
        return k

    @_jit
    def _level_nb(X, a, Q, eye, q_is_eye, Z, lam, threshold, eta):  # pragma: no cover - compiled
        """``(P2, P1)`` of one level from ``X = J Q`` and its active rows' activations ``a``; ``Z``:
        orthonormal rows spanning this level's and every level above's rows of ``X``. ``R = I - Q``
        is a sum over the levels above of ``Q P2 X``, so its rows lie in that span too, and so does
        the range of ``X^T A X + eta R^T R``: its RegPinv is taken there."""
        m, n = X.shape
        if m < n:
            r = np.empty(m)
            for i in range(m):
                r[i] = np.sqrt(a[i])
            B = _scale_rows_nb(X, r)
            # B^T U diag(f(s)) U^T A^(3/2), with U diag(f) U^T = RegPinv(B B^T).
            P2 = _scale_cols_nb(_mm(B.T, _reg_pinv_psd_nb(_mm(B, B.T), lam, threshold)), _vmul_nb(a, r))
        else:
            XtA = _scale_cols_nb(X.T, a)
            P2 = _mm(_reg_pinv_psd_nb(_mm(XtA, X), lam, threshold), _scale_cols_nb(XtA, a))
        R = _add_scaled_nb(eye, -1.0, Q)
        if q_is_eye or not _nonzero_nb(R):
            return P2, P2
        if Z.shape[0] < n:
            # In the span: Z M Z^T = (X Z^T)^T A (X Z^T) + eta (R Z^T)^T (R Z^T), and
            # P1 = Z^T RegPinv(Z M Z^T) (X Z^T)^T A^2, with no n x n product at all.
            XZ = _mm(X, Z.T)
            RZ = _mm(R, Z.T)
            Ms = _add_scaled_nb(_mm(_scale_cols_nb(XZ.T, a), XZ), eta, _mm(RZ.T, RZ))
            XZtA2 = _scale_cols_nb(XZ.T, _vmul_nb(a, a))
            return P2, _mm(Z.T, _mm(_reg_pinv_psd_nb(Ms, lam, threshold), XZtA2))
        XtA = _scale_cols_nb(X.T, a)
        Mr = _add_scaled_nb(_mm(XtA, X), eta, _mm(R.T, R))
        return P2, _mm(_reg_pinv_psd_nb(Mr, lam, threshold), _scale_cols_nb(XtA, a))

    @_jit
    def _residual_nb(Q, eye, q_is_eye, lam, threshold, eta):  # pragma: no cover - compiled
        """``(RegPinv(Q^T Q), RegPinv(Q^T Q + eta R^T R))`` of the residual-damping level."""
        M = _mm(Q.T, Q)
        Rp2 = _reg_pinv_psd_nb(M, lam, threshold)
        R = _add_scaled_nb(eye, -1.0, Q)
        if q_is_eye or not _nonzero_nb(R):
            return Rp2, Rp2
        return Rp2, _reg_pinv_psd_nb(_add_scaled_nb(M, eta, _mm(R.T, R)), lam, threshold)

    @_jit
    def _kernel_nb(
        a_all, J_all, x_all, starts, n, lam, threshold, eta, task_level, row0, dim
    ):  # pragma: no cover - compiled
        """The hierarchy's command ``ydot`` and ``K = d ydot / d xdot`` of the ``dim`` rows from
        ``row0`` of level ``task_level`` (their columns of ``G``, then ``I - G J`` below, then the
        residual's); ``task_level = -1``, ``dim = 0``: the command alone, every level in vector
        form. One kernel for both: compiling is most of a fresh checkout's first solve (~11 s here)."""
        eye = _eye_nb(n)
        # Counters and flags start from runtime values, not literals: a literal True or 0 passed
        # to a compiled callee makes numba compile that callee twice (once for the literal).
        zero = starts[0] - starts[0]
        Q = _eye_nb(n)
        rho = np.zeros(n)
        K = np.zeros((n, dim))
        found = False
        q_is_eye = zero == 0
        Z = np.zeros((n, n))
        nz = zero
        X_rows = np.empty((a_all.shape[0], n))
        n_rows = zero
        n_done = zero
        for level in range(starts.shape[0] - 1):
            lo, hi = starts[level], starts[level + 1]
            m = 0
            for i in range(lo, hi):
                if a_all[i] != 0.0:
                    m += 1
            if m == 0:
                if level == task_level:
                    found = True  # K stays 0: the task asks nothing at this step
                continue
            idx = np.empty(m, dtype=np.int64)
            k = 0
            for i in range(lo, hi):
                if a_all[i] != 0.0:
                    idx[k] = i
                    k += 1
            a, J, x = _gather_nb(a_all, J_all, x_all, idx)
            X = _mm(J, Q)
            for r in range(m):
                for c in range(n):
                    X_rows[n_rows + r, c] = X[r, c]
            n_rows += m
            if not q_is_eye:
                nz = _extend_basis_nb(Z, nz, X_rows[n_done:n_rows])
                n_done = n_rows
            P2, P1 = _level_nb(X, a, Q, eye, q_is_eye, Z[:nz], lam, threshold, eta)
            # Q P2 (n x m) once: with it the update of Q is two n x n x m products, not n^3.
            QP2 = _mm(Q, P2)
            if not found and level != task_level:
                rho = _vadd_nb(rho, 1.0, _mv(QP2, _mv(X, _mv(P1, _vadd_nb(x, -1.0, _mv(J, rho))))))
            else:
                G = _mm(QP2, _mm(X, P1))
                rho = _vadd_nb(rho, 1.0, _mv(G, _vadd_nb(x, -1.0, _mv(J, rho))))
                if found:
                    K = _add_scaled_nb(K, -1.0, _mm(G, _mm(J, K)))
                else:
                    for c in range(m):  # rows of zero activation are dropped: their columns stay 0
                        j = idx[c] - lo - row0
                        if 0 <= j < dim:
                            for r in range(n):
                                K[r, j] = G[r, c]
                    found = True
            Q = _add_scaled_nb(Q, -1.0, _mm(QP2, X))
            q_is_eye = False
        if dim == 0:
            if not _vnonzero_nb(rho):  # no level asked for anything: the command is exactly zero
                return np.zeros(n), K
            Rp2, Rp1 = _residual_nb(Q, eye, q_is_eye, lam, threshold, eta)
            return _vadd_nb(rho, -1.0, _mv(Q, _mv(Rp2, _mv(Q.T, _mv(Q, _mv(Rp1, _mv(Q.T, rho))))))), K
        Rp2, Rp1 = _residual_nb(Q, eye, q_is_eye, lam, threshold, eta)
        G = _mm(Q, _mm(Rp2, _mm(Q.T, _mm(Q, _mm(Rp1, Q.T)))))
        if _vnonzero_nb(rho):
            rho = _vadd_nb(rho, -1.0, _mv(G, rho))
        return rho, _add_scaled_nb(K, -1.0, _mm(G, K))

    def _solve_nb(a_all, J_all, x_all, starts, n, lam, threshold, eta):  # pragma: no cover - compiled
        """The command of the hierarchy (the kernel without a map)."""
        return _kernel_nb(a_all, J_all, x_all, starts, n, lam, threshold, eta, -1, 0, 0)[0]


def _part(A, J, xdot, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One task's ``(a, J, xdot)`` as float arrays of consistent shapes (m, m x n, m)."""
    if not (isinstance(J, np.ndarray) and J.ndim == 2 and J.dtype == np.float64):
        J = np.atleast_2d(np.asarray(J, dtype=float))
    m = J.shape[0]
    if J.shape[1] != n:
        raise ValueError(f"a task's Jacobian has {J.shape[1]} columns, expected n = {n}")
    a = _activation_vector(A, m)
    if not (isinstance(xdot, np.ndarray) and xdot.shape == (m,) and xdot.dtype == np.float64):
        xdot = np.asarray(xdot, dtype=float).reshape(m)
    return a, J, xdot


_F64 = np.float64  # arrays numba returns carry equal dtypes, not the same object: compare types


def conforming(A, J, xdot, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(a, J, xdot)`` of one task ready to stack: what every task returns (float arrays of shapes
    m, m x n, m) passes as it is; anything else is converted and checked by :func:`_part`."""
    if (
        type(J) is np.ndarray
        and type(A) is np.ndarray
        and type(xdot) is np.ndarray
        and J.ndim == 2
        and J.shape[1] == n
        and A.shape == xdot.shape == (J.shape[0],)
        and J.dtype.type is _F64
        and A.dtype.type is _F64
        and xdot.dtype.type is _F64
    ):
        return A, J, xdot
    return _part(A, J, xdot, n)


def _stack(level_parts, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every task's rows stacked once ``(a, J, xdot)``, with the first row of each level (and the end)."""
    a_parts, J_parts, x_parts, starts = [], [], [], [0]
    rows = 0
    for parts in level_parts:
        for A, J, xdot in parts:
            A, J, xdot = conforming(A, J, xdot, n)
            a_parts.append(A)
            J_parts.append(J)
            x_parts.append(xdot)
            rows += J.shape[0]
        starts.append(rows)
    return _concatenated(a_parts, J_parts, x_parts, starts, n)


def _plain(v: np.ndarray) -> bool:
    """C-contiguous and writable, as every concatenation is: the kernel compiled for such arrays
    would compile once more for a read-only or strided one (~20 s)."""
    flags = v.flags
    return flags.c_contiguous and flags.writeable


def _concatenated(a_parts, J_parts, x_parts, starts, n: int):
    if not a_parts:
        return np.zeros(0), np.zeros((0, n)), np.zeros(0), np.array(starts, dtype=np.int64)
    if len(a_parts) == 1 and all(_plain(v) for v in (a_parts[0], J_parts[0], x_parts[0])):
        # One task: its own arrays (the kernel reads them, never writes).
        return a_parts[0], J_parts[0], x_parts[0], np.array(starts, dtype=np.int64)
    # Activations and references in one concatenation (two views of it): one call less per solve.
    ax = np.concatenate([*a_parts, *x_parts])
    rows = ax.shape[0] // 2
    return ax[:rows], np.concatenate(J_parts), ax[rows:], np.array(starts, dtype=np.int64)


def _solve_compiled(level_parts, n: int, lam: float, threshold: float, eta: float) -> np.ndarray:
    """The hierarchy in one call of the compiled kernel: every task's rows stacked once, with the
    row range of each level."""
    return _kernel_solve(*_stack(level_parts, n), n, lam, threshold, eta)


def _kernel_solve(a, J, x, starts, n: int, lam: float, threshold: float, eta: float) -> np.ndarray:
    if a.size == 0:
        return np.zeros(n)
    try:
        return _solve_nb(a, J, x, starts, n, lam, threshold, eta)
    except np.linalg.LinAlgError:  # LAPACK refuses non-finite input: the command is NaN, as in numpy
        return np.full(n, np.nan)


def solve_stacked(
    a_parts: Sequence[np.ndarray],
    J_parts: Sequence[np.ndarray],
    x_parts: Sequence[np.ndarray],
    starts: Sequence[int],
    n: int,
    lam: float = DEFAULT_LAMBDA,
    threshold: float = DEFAULT_THRESHOLD,
    eta: float = DEFAULT_ETA,
    task_level: int = -1,
    row0: int = 0,
    dim: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """``(ydot, K)`` of a hierarchy given as every task's :func:`conforming` rows in priority order
    and ``starts``, the index of each non-empty level's first task row (and the end): what the
    unified hierarchy collects while it evaluates its tasks, with no second pass over them.
    ``K`` (n x dim) is ``d ydot / d xdot`` of the ``dim`` rows from ``row0`` of level
    ``task_level`` (an index into the levels ``starts`` delimits); ``dim = 0``: the command alone
    and an n x 0 ``K``. Requires ``COMPILED``."""
    a, J, x, st = _concatenated(a_parts, J_parts, x_parts, starts, n)
    if dim == 0:
        return _kernel_solve(a, J, x, st, n, lam, threshold, eta), np.zeros((n, 0))
    return _kernel_map(a, J, x, st, n, lam, threshold, eta, task_level, row0, dim)


def _kernel_map(a, J, x, starts, n, lam, threshold, eta, task_level, row0, dim):
    if a.size == 0:
        return np.zeros(n), np.zeros((n, dim))
    try:
        return _kernel_nb(a, J, x, starts, n, lam, threshold, eta, task_level, row0, dim)
    except np.linalg.LinAlgError:  # LAPACK refuses non-finite input: NaN, as in numpy
        return np.full(n, np.nan), np.full((n, dim), np.nan)


def solve_levels(
    level_parts: Iterable[Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]]],
    n: int,
    lam: float = DEFAULT_LAMBDA,
    threshold: float = DEFAULT_THRESHOLD,
    eta: float = DEFAULT_ETA,
) -> np.ndarray:
    """``solve`` with each level given as the ``(A, J, xdot)`` of the tasks it stacks (in order);
    an empty level is skipped. Returns the command ``ydot`` (n)."""
    if COMPILED:
        return _solve_compiled(level_parts, n, lam, threshold, eta)
    levels = [parts[0] if len(parts) == 1 else stack_levels(parts) for parts in level_parts if parts]
    return _solve_numpy(levels, n, lam, threshold, eta)


def solve(
    levels: Iterable[tuple[np.ndarray, np.ndarray, np.ndarray]],
    n: int,
    lam: float = DEFAULT_LAMBDA,
    threshold: float = DEFAULT_THRESHOLD,
    eta: float = DEFAULT_ETA,
) -> np.ndarray:
    """Solve a whole hierarchy: ``levels`` is a sequence of ``(A, J, xdot)`` in priority order.

    A last residual-damping level (``A = I``, ``J = I``, ``xdot = 0``) makes zero whatever no
    level asked for. Returns the command ``ydot`` (n), in the columns' units of the ``J``s.
    Runs compiled when numba is installed (see ``COMPILED``), else in numpy; both give the
    numbers of ``icat_level`` applied level by level.
    """
    if COMPILED:
        return _solve_compiled([(level,) for level in levels], n, lam, threshold, eta)
    return _solve_numpy(levels, n, lam, threshold, eta)


def stack_levels(
    parts: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stack several tasks sharing one priority level into one ``(a, J, xdot)``."""
    a = np.concatenate([np.asarray(p[0], dtype=float).reshape(-1) for p in parts])
    J = np.vstack([np.atleast_2d(p[1]) for p in parts])
    xdot = np.concatenate([np.asarray(p[2], dtype=float).reshape(-1) for p in parts])
    return a, J, xdot


def icat_level_gain(
    A: np.ndarray,
    J: np.ndarray,
    Q: np.ndarray,
    lam: float = DEFAULT_LAMBDA,
    threshold: float = DEFAULT_THRESHOLD,
    eta: float = DEFAULT_ETA,
) -> tuple[np.ndarray, np.ndarray]:
    """One level of iCAT as linear maps: returns ``(Q_new, G)`` with ``G = Q P2 W`` (n x m), so
    that :func:`icat_level` gives ``rho_new = rho + G (xdot - J rho)``. ``G`` does not depend on
    the reference: it is what propagates a reference map through the levels below."""
    J = np.atleast_2d(np.asarray(J, dtype=float))
    m, n = J.shape
    a = _activation_vector(A, m)
    G = np.zeros((n, m))
    active = a != 0.0
    if not active.any():
        return Q, G
    X = J[active] @ Q
    P2 = _p2(X, a[active], lam, threshold)
    R = _regularisation(Q)
    P1 = P2 if R is None else _p1(X, a[active], R, lam, threshold, eta)
    # Rows of zero activation are dropped by icat_level: their columns of G are zero.
    G[:, active] = Q @ (P2 @ (X @ P1))
    return Q - Q @ (P2 @ X), G
