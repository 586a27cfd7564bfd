"""N spheres at degrees in the hundreds: every pair translated along its own axis, solved
matrix-free. A converged reference for clusters (a sphere with several close neighbours).

Why: the dense solver (:mod:`hydro_plugin.exact.multipole`) stores the (N L^2)^2 system, so it
stops near L = 30 to 60, which converges only for gaps above about 0.05 R; the chain's solver
(:mod:`hydro_plugin.exact.chain`) reaches contact but only for centres on one line. Here the
translation from sphere j to sphere i is done in the frame of their line of centres, where it
keeps the order m (coaxial's translation, :func:`hydro_plugin.exact.coaxial._translation`):
rotate the coefficients of degree n by a (2n+1)^2 matrix, translate per m, rotate back. The
storage is a few L^3 numbers per pair, and one product with I - M costs about 10 L^3
operations per pair and right-hand side (the 3N motions are solved together), so the system
(the same equations and unknowns as multipole's, in complex form) is solved by GMRES at
degrees in the hundreds. Memory: the pairs' matrices (130 MB per pair at L = 144) and the
Krylov basis (61 vectors of N (L + 1)^2 x 3N complex numbers: 550 MB for three spheres at
L = 144, growing like N^2; beyond about five spheres at that degree it needs gigabytes).

Harmonics: Y_n^m = sqrt((n-|m|)!/(n+|m|)!) P_n^|m|(cos theta) e^{i m varphi}, no Condon-Shortley
phase, as in multipole. A rotation acts on each degree linearly: y_n(Rot u) = W_n y_n(u) for
the vector y_n = (Y_n^-n, ..., Y_n^n). About z by a, W_n = diag(e^{i m a}); about y by b,
W_n = expm(b G_n) with G_n the matrix of z d/dx - x d/dz on y_n, from the ladder relations
(L_+- of the orthonormal harmonics, whose phases differ from ours by (-1)^m for m >= 0):
G_n[m, m + 1] = s_m sqrt(n(n+1) - m(m+1)) / 2 and G_n[m, m - 1] = -s'_m sqrt(n(n+1) - m(m-1)) / 2,
with the signs s of that phase change. G_n is real antisymmetric; expm(b G_n) comes from the
eigenvectors of i G_n (eigenvalues -n..n), computed once per degree. The frame of the pair, with
q = c_j - c_i along +z, is u' = Ry(-theta) Rz(-varphi) u (theta, varphi: q's angles); the
coefficients there are x' = W_y(-theta)_n diag(e^{i m varphi}) x per degree.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import scipy.sparse

from hydro_plugin.exact.blas_threads import single_blas_thread
from hydro_plugin.exact.coaxial import _translation, extrapolate
from hydro_plugin.exact.spheres import checked_spheres


def _phase_sign(m: np.ndarray) -> np.ndarray:
    """Our Y_n^m over the orthonormal Condon-Shortley one, up to a factor of the degree:
    (-1)^m for m >= 0, 1 for m < 0."""
    return np.where(m >= 0, (-1.0) ** np.abs(m), 1.0)


@cache
def _y_eigen(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(V, lam): i G_n = V diag(lam) V^H, G_n the generator of rotations about y on y_n."""
    m = np.arange(-n, n + 1)
    s = _phase_sign(m)
    G = np.zeros((2 * n + 1, 2 * n + 1))
    up = np.sqrt(n * (n + 1) - m[:-1] * (m[:-1] + 1)) / 2.0  # m -> m + 1
    G[np.arange(2 * n), np.arange(1, 2 * n + 1)] = up * s[:-1] / s[1:]
    G[np.arange(1, 2 * n + 1), np.arange(2 * n)] = -up * s[1:] / s[:-1]
    lam, V = np.linalg.eigh(1j * G)
    return V, lam


def rotation_y(n: int, b: float) -> np.ndarray:
    """W_n (real, orthogonal, (2n+1)^2): y_n(Ry(b) u) = W_n y_n(u), Ry(b) the rotation by b
    about y (right-handed)."""
    V, lam = _y_eigen(n)
    return ((V * np.exp(-1j * b * lam)) @ V.conj().T).real


def harmonics(L: int, u: np.ndarray) -> np.ndarray:
    """y[n, m + L] = Y_n^m(u) for a unit vector u, |m| <= n <= L (zero elsewhere): the
    convention above (multipole.legendre_table), for checking the rotations."""
    from hydro_plugin.exact.multipole import legendre_table

    P = legendre_table(L, float(u[2]), math.hypot(u[0], u[1]))
    m = np.arange(-L, L + 1)
    n = np.arange(L + 1)[:, None]
    vals = P[n, np.minimum(np.abs(m), n)] * np.exp(1j * m * math.atan2(u[1], u[0]))
    return np.where(np.abs(m) <= n, vals, 0.0)


def _block_matrix(size: int, blocks) -> scipy.sparse.csr_matrix:
    """A sparse (size x size) matrix from (indices, dense block) pairs: each block placed at
    the rows and columns of its indices."""
    rows, cols, vals = [], [], []
    for k, M in blocks:
        rows.append(np.repeat(k, len(k)))
        cols.append(np.tile(k, len(k)))
        vals.append(M.ravel())
    return scipy.sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                    np.concatenate(cols))), shape=(size, size))  # fmt: skip


class _Pair:
    """The translations between spheres i < j in their frame, as sparse matrices on one
    sphere's coefficients: U (to the frame: W_y(-theta) e^{i m varphi} per degree, unitary) and
    coaxial's translation per order m both ways; M^ij = U^H T_ij U."""

    def __init__(self, L: int, R_i: float, R_j: float, q: np.ndarray):
        d = float(np.linalg.norm(q))
        theta = math.atan2(math.hypot(q[0], q[1]), q[2])  # acos loses sqrt(eps) at the axis
        varphi = math.atan2(q[1], q[0])
        self.U = _block_matrix((L + 1) ** 2, (
            (np.arange(n * n, n * n + 2 * n + 1),
             rotation_y(n, -theta) * np.exp(1j * np.arange(-n, n + 1) * varphi)[None, :])
            for n in range(1, L + 1)))  # fmt: skip
        self.to_i = self._coaxial(L, R_i, R_j, d)  # source j at +d z
        self.to_j = self._coaxial(L, R_j, R_i, -d)

    @staticmethod
    def _coaxial(L: int, R_t: float, R_s: float, c: float) -> scipy.sparse.csr_matrix:
        """Coaxial's translation per order m (degrees max(1, |m|)..L), source at c z."""
        def block(m: int) -> tuple[np.ndarray, np.ndarray]:
            n = np.arange(max(1, abs(m)), L + 1)
            return n * n + n + m, _translation(abs(m), L, R_t, R_s, c)

        return _block_matrix((L + 1) ** 2, (block(m) for m in range(-L, L + 1)))

    def apply(self, X_i: np.ndarray, X_j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(M^ij X_j, M^ji X_i): what each sphere's condition gets from the other (columns of
        X are independent right-hand sides)."""
        def back(Y: np.ndarray) -> np.ndarray:  # U^H Y without storing U^H
            return (self.U.T @ Y.conj()).conj()

        return back(self.to_i @ (self.U @ X_j)), back(self.to_j @ (self.U @ X_i))


def _block_gmres(apply, B: np.ndarray, rtol: float, restart: int = 60,
                 cycles: int = 20) -> tuple[np.ndarray, int]:  # fmt: skip
    """X with apply(X) = B, column by column (columns independent; GMRES run in lockstep so
    that each product with the operator serves every column): restarted GMRES with modified
    Gram-Schmidt, stopped when every residual is below rtol x its right-hand side. Returns X
    and the number of products."""
    X = np.zeros_like(B)
    goal = rtol * np.linalg.norm(B, axis=0)
    Rk, products = B.copy(), 0  # the residual of the start X = 0
    for cycle in range(cycles + 1):
        beta = np.linalg.norm(Rk, axis=0)
        if np.all(beta <= goal):
            return X, products
        if cycle == cycles:
            break
        V = [Rk / np.where(beta > 0, beta, 1.0)]
        H = np.zeros((restart + 1, restart, B.shape[1]), dtype=B.dtype)
        for k in range(restart):
            w = apply(V[k])
            products += 1
            for j in range(k + 1):
                H[j, k] = np.einsum("ic,ic->c", V[j].conj(), w)
                w = w - V[j] * H[j, k]
            H[k + 1, k] = np.linalg.norm(w, axis=0)
            V.append(w / np.where(H[k + 1, k] > 0, H[k + 1, k], 1.0))
            ys, res = [], []
            for c in range(B.shape[1]):
                e1 = np.zeros(k + 2, dtype=B.dtype)
                e1[0] = beta[c]
                y = np.linalg.lstsq(H[: k + 2, : k + 1, c], e1, rcond=None)[0]
                ys.append(y)
                res.append(np.linalg.norm(H[: k + 2, : k + 1, c] @ y - e1))
            if np.all(np.array(res) <= goal) or k == restart - 1:
                X = X + sum(V[j] * np.array([y[j] for y in ys]) for j in range(k + 1))
                break
        Rk = B - apply(X)  # the true residual, checked at the top
        products += 1
    raise RuntimeError(f"cluster: GMRES did not reach {rtol} in {products} products")


def _degree_one() -> np.ndarray:
    """g (3, 3): row e = x, y, z, columns m = -1, 0, 1: e . n = sum_m g_m Y_1^m."""
    s = 1.0 / math.sqrt(2.0)
    return np.array([[s, 0.0, s], [1j * s, 0.0, -1j * s], [0.0, 1.0, 0.0]])


@single_blas_thread()
def cluster_added_mass_at(centres, radii, L: int, rho: float = 1.0,
                          rtol: float = 1e-13) -> tuple[np.ndarray, int]:  # fmt: skip
    """(A, products): A (3N x 3N, rho and the isolated added masses included) of spheres at
    `centres` at the fixed degree L, the system solved by GMRES to `rtol` for the 3N motions at
    once (the number of products with the operator returned). Spheres may touch."""
    if not (isinstance(L, (int, np.integer)) and L >= 1):
        raise ValueError(f"the degree L must be an integer >= 1, got {L!r}")
    centres, radii = checked_spheres(centres, radii, touching=True)
    ell = float(np.max(radii))
    centres, radii = centres / ell, radii / ell
    N = len(radii)
    size = (L + 1) ** 2
    pairs = [(i, j, _Pair(L, radii[i], radii[j], centres[j] - centres[i]))
             for i in range(N) for j in range(i + 1, N)]  # fmt: skip

    def apply(V: np.ndarray) -> np.ndarray:  # (I - M) V, V (N size, columns)
        X = V.reshape(N, size, -1)
        out = X.copy()
        for i, j, pair in pairs:
            to_i, to_j = pair.apply(X[i], X[j])
            out[i] -= to_i
            out[j] -= to_j
        return out.reshape(N * size, -1)

    g = _degree_one()
    X0 = np.zeros((N, size, 3 * N), dtype=complex)  # column 3 s + e: sphere s along e
    for s in range(N):
        X0[s, 1:4, 3 * s : 3 * s + 3] = -0.5 * radii[s] * g.T
    X0 = X0.reshape(N * size, 3 * N)
    delta, products = _block_gmres(apply, X0 - apply(X0), rtol)  # (I - M) delta = M x0
    D = delta.reshape(N, size, 3 * N)[:, 1:4, :]  # degree 1, m = -1, 0, 1
    A = np.diag(np.repeat((2.0 / 3.0) * math.pi * radii**3, 3))
    for t in range(N):
        A[:, 3 * t : 3 * t + 3] += -4.0 * math.pi * radii[t] ** 2 * (D[t].T @ g.conj().T).real
    return rho * ell**3 * 0.5 * (A + A.T), products


def cluster_added_mass(centres, radii, rho: float = 1.0, L_max: int = 144, step: int = 12,
                       progress: bool = False) -> tuple[np.ndarray, float]:  # fmt: skip
    """(A, error): A (3N x 3N) extrapolated in L from the degrees that are multiples of `step`
    between L_max / 4 and L_max, fitted by coaxial's model (a constant plus L^-2 and L^-3 with
    logs; the constant is taken), and error, twice the change of A when the two highest degrees
    are left out, relative to A's largest entry (an estimate).

    Why multiples of 12: at contact the error of the fixed degree oscillates with L as well as
    decaying, with the period of the cluster's angles (2 on a line, as in exact.chain; 6 for an
    equilateral triangle; 4 for a right angle); sampling one phase of it leaves a smooth decay.
    For other angles choose `step` accordingly, or read `error`. Away from contact the degrees
    have converged and the fit returns them. `progress`: a bar over the degrees (tqdm)."""
    from tqdm import tqdm

    if not all(isinstance(k, (int, np.integer)) and k >= 1 for k in (L_max, step)):
        raise ValueError(f"L_max and step must be integers >= 1, got {L_max!r}, {step!r}")
    Ls = [L for L in range(step, L_max + 1, step) if L >= L_max / 4]
    if len(Ls) < 9:
        raise ValueError(f"need at least 9 degrees for the fit, got {Ls} (L_max {L_max}, "
                         f"step {step})")  # fmt: skip
    vals = np.array([cluster_added_mass_at(centres, radii, L, rho)[0]
                     for L in tqdm(Ls, desc="cluster degrees", disable=not progress)])  # fmt: skip
    A, A_lo = extrapolate(Ls, vals)
    return A, 2.0 * float(np.abs(A - A_lo).max() / np.abs(A).max())
