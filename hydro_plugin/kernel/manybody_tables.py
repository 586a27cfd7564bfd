"""Translation blocks of the N-sphere multipole system, for the compiled many-body kernel.

The same equations as :mod:`hydro_plugin.exact.multipole` (read its docstring first): about each
centre the potential is a sum of exterior solid harmonics of degree n = 1..L, in K = L (L + 2)
real unknowns per sphere (layout [Re x_n0, Re x_n1, Im x_n1, ..., Re x_nn, Im x_nn], offset
n^2 - 1), and the Neumann condition on sphere i reads x_i - sum_j M^{ij} x_j = x0_i with

    M^{ij}_{ab} = (n/(n+1)) R_i^n R_j^(n'+1) (Cp_ab Y[p_ab] + Cm_ab Y[m_ab]),

Y the irregular solid harmonics Y_N^M(Q) / |Q|^(N+1) of Q = c_j - c_i (N = n + n' <= 2L, M >= 0,
real and imaginary parts in one array) and Cp, Cm real coefficients that depend on the degrees
only. Those are tabulated once per L (:func:`fill_coefficients`), so a block costs a gather and
two multiply-adds per entry (:func:`fill_block`).

Two facts make the kernel cheap. With D_a = w_a (n+1)/n R_i (w = 1 for m = 0, 2 for m > 0,
the weight of the real parts), D (I - M) is symmetric (positive definite for separated spheres),
so only the blocks i < j are stored (M^{ji} = D_j^-1 (M^{ij})^T D_i), and the adjoint of the
system is the system itself. And a bilinear form u.M(Y) w is linear in the table Y, so its
derivatives along Q (the forces) need only the gradient tables of Y (:func:`gradient_tables`, by
the ladder relations of the irregular harmonics) contracted with one accumulated dual table
(:func:`accumulate_dual`), O(L^2) per direction.
"""

from __future__ import annotations

import math

import numpy as np

from hydro_plugin.kernel.jit import kernel


@kernel
def table_size(L):
    """Entries of one harmonic table (degrees N <= 2L + 1, 0 <= M <= N), per part (Re or Im)."""
    return (2 * L + 2) * (2 * L + 3) // 2


@kernel
def flat(N, M):
    """Index of (N, M >= 0) in a harmonic table."""
    return N * (N + 1) // 2 + M


@kernel
def unknown_index(n, m, part):
    """Index of Re (part 0) or Im (part 1) x_nm among the K real unknowns of one sphere."""
    if m == 0:
        return n * n - 1
    return n * n - 2 + 2 * m + part


@kernel
def fill_coefficients(L, cp, cm, ip, im, degree, weight):
    """Tabulate the degree-only parts of the blocks: cp, cm (K*K), the table indices ip, im
    (K*K, stored as floats; imaginary parts offset by :func:`table_size`), and per unknown its
    degree n and real-part weight w (K each).

    Derived from the multipole-to-local theorem in the form of multipole._layout: the complex
    coefficient of T(n m; n' +-m') is (-1)^n' i^(|m -+ m'| - m - m') sqrt((N-|M|)!(N+|M|)! /
    ((n-m)!(n+m)!(n'-m')!(n'+m')!)) with M = +-m' - m, and the power of i is even, so the
    coefficient is real; Y_N^(-M) = conj(Y_N^M) folds M < 0 onto the stored M >= 0."""
    K = L * (L + 2)
    T = table_size(L)
    for n in range(1, L + 1):
        for m in range(n + 1):
            for part in range(2 if m > 0 else 1):
                a = unknown_index(n, m, part)
                degree[a] = n
                weight[a] = 1.0 if m == 0 else 2.0
                for n2 in range(1, L + 1):
                    N = n + n2
                    base = math.lgamma(n - m + 1.0) + math.lgamma(n + m + 1.0)
                    for m2 in range(n2 + 1):
                        fact = base + math.lgamma(n2 - m2 + 1.0) + math.lgamma(n2 + m2 + 1.0)
                        Mp = m2 - m
                        Mm = -m2 - m
                        sign_n2 = -1.0 if n2 % 2 == 1 else 1.0
                        ph_p = sign_n2 * (-1.0 if min(m, m2) % 2 == 1 else 1.0)
                        Cp = ph_p * math.exp(
                            0.5 * (math.lgamma(N - abs(Mp) + 1.0) + math.lgamma(N + abs(Mp) + 1.0)
                                   - fact))  # fmt: skip
                        Cm = 0.0
                        if m2 > 0:
                            Cm = sign_n2 * math.exp(
                                0.5 * (math.lgamma(N - abs(Mm) + 1.0)
                                       + math.lgamma(N + abs(Mm) + 1.0) - fact))  # fmt: skip
                        sp = 1.0 if Mp >= 0 else -1.0
                        sm = 1.0 if Mm >= 0 else -1.0
                        tp = flat(N, abs(Mp))
                        tm = flat(N, abs(Mm))
                        for part2 in range(2 if m2 > 0 else 1):
                            b = unknown_index(n2, m2, part2)
                            k = a * K + b
                            if part == 0 and part2 == 0:  # Re(Tp) + Re(Tm)
                                cp[k], cm[k], ip[k], im[k] = Cp, Cm, tp, tm
                            elif part == 0:  # -Im(Tp) + Im(Tm)
                                cp[k], cm[k] = -Cp * sp, Cm * sm
                                ip[k], im[k] = T + tp, T + tm
                            elif part2 == 0:  # Im(Tp) + Im(Tm)
                                cp[k], cm[k] = Cp * sp, Cm * sm
                                ip[k], im[k] = T + tp, T + tm
                            else:  # Re(Tp) - Re(Tm)
                                cp[k], cm[k], ip[k], im[k] = Cp, -Cm, tp, tm


@kernel
def irregular_table(L, q0, q1, q2, Y):
    """Y[flat(N, M)] + i Y[T + flat(N, M)] = Pbar_N^M(cos alpha) e^(i M beta) / |q|^(N+1) for
    N <= 2L + 1 (Pbar = sqrt((N-M)!/(N+M)!) P_N^M, no Condon-Shortley phase), by the stable
    recurrences of multipole.legendre_table."""
    T = table_size(L)
    top = 2 * L + 1
    r = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    rxy = math.sqrt(q0 * q0 + q1 * q1)
    x = q2 / r
    s = rxy / r
    cb, sb = (q0 / rxy, q1 / rxy) if rxy > 0.0 else (1.0, 0.0)
    Y[flat(0, 0)] = 1.0
    for m in range(1, top + 1):
        Y[flat(m, m)] = Y[flat(m - 1, m - 1)] * s * math.sqrt((2 * m - 1) / (2 * m))
    for m in range(top):
        Y[flat(m + 1, m)] = x * math.sqrt(2 * m + 1) * Y[flat(m, m)]
    for m in range(top + 1):
        for N in range(m + 2, top + 1):
            back = math.sqrt((N - 1) ** 2 - m * m) * Y[flat(N - 2, m)]
            Y[flat(N, m)] = ((2 * N - 1) * x * Y[flat(N - 1, m)] - back) / math.sqrt(N * N - m * m)
    inv = 1.0 / r
    cm, sm = 1.0, 0.0  # cos, sin of m beta
    for m in range(top + 1):
        scale = inv ** (m + 1)
        for N in range(m, top + 1):
            v = Y[flat(N, m)] * scale
            Y[flat(N, m)] = v * cm
            Y[T + flat(N, m)] = v * sm
            scale *= inv
        cm, sm = cm * cb - sm * sb, sm * cb + cm * sb


@kernel
def gradient_tables(L, Y, dY):
    """dY[c] (c = 0, 1, 2: d/dq_x, d/dq_y, d/dq_z of the table Y, degrees N <= 2L) by the
    ladder relations d_z Y_N^M = -sqrt((N+1)^2 - M^2) Y_{N+1}^M and
    (d_x +- i d_y) Y_N^M = -+ sgn sqrt((N +- M + 1)(N +- M + 2)) Y_{N+1}^(M +- 1) (multipole.
    _irregular_gradient), with Y_{N+1}^(-1) = conj(Y_{N+1}^1). dY has shape (3, 2 T)."""
    T = table_size(L)
    for N in range(2 * L + 1):
        for M in range(N + 1):
            t = flat(N, M)
            up_r, up_i = Y[flat(N + 1, M)], Y[T + flat(N + 1, M)]
            cz = -math.sqrt((N + 1.0) ** 2 - M * M)
            dY[2, t], dY[2, T + t] = cz * up_r, cz * up_i
            cpl = -math.sqrt((N + M + 1.0) * (N + M + 2.0))
            pr, pi = cpl * Y[flat(N + 1, M + 1)], cpl * Y[T + flat(N + 1, M + 1)]
            cmi = math.sqrt((N - M + 1.0) * (N - M + 2.0))
            if M > 0:
                mr, mi = cmi * Y[flat(N + 1, M - 1)], cmi * Y[T + flat(N + 1, M - 1)]
            else:  # -sqrt(..) conj(Y_{N+1}^1)
                mr, mi = -cmi * Y[flat(N + 1, 1)], cmi * Y[T + flat(N + 1, 1)]
            dY[0, t], dY[0, T + t] = 0.5 * (pr + mr), 0.5 * (pi + mi)
            dY[1, t], dY[1, T + t] = 0.5 * (pi - mi), -0.5 * (pr - mr)  # (d+ - d-) / 2i


@kernel
def radial_scales(L, Ri, Rj, degree, rs, cs):
    """rs_a = (n/(n+1)) Ri^n (target rows) and cs_b = Rj^(n'+1) (source columns)."""
    for a in range(degree.shape[0]):
        n = degree[a]
        rs[a] = n / (n + 1.0) * Ri**n
        cs[a] = Rj ** (n + 1.0)


@kernel
def fill_block(cp, cm, ip, im, rs, cs, Y, out):
    """out (K, K) = M^{ij} for the table Y of Q = c_j - c_i and the scales of (Ri, Rj)."""
    K = rs.shape[0]
    for a in range(K):
        ra = rs[a]
        row = a * K
        for b in range(K):
            k = row + b
            out[a, b] = ra * cs[b] * (cp[k] * Y[int(ip[k])] + cm[k] * Y[int(im[k])])


@kernel
def accumulate_dual(cp, cm, ip, im, rs, cs, u, w, G):
    """G (2T) <- the dual table of the bilinear form u.M(Y) w = sum_t G[t] Y[t] (G zeroed)."""
    K = rs.shape[0]
    G[:] = 0.0
    for a in range(K):
        ua = u[a] * rs[a]
        if ua == 0.0:
            continue
        row = a * K
        for b in range(K):
            k = row + b
            f = ua * cs[b] * w[b]
            G[int(ip[k])] += f * cp[k]
            G[int(im[k])] += f * cm[k]


def coefficient_arrays(L: int) -> tuple:
    """The degree-only tables as numpy arrays (cp, cm, ip, im, degree, weight): for tests."""
    K = L * (L + 2)
    cp, cm, ip, im = (np.zeros(K * K) for _ in range(4))
    degree, weight = np.zeros(K), np.zeros(K)
    fill_coefficients(L, cp, cm, ip, im, degree, weight)
    return cp, cm, ip, im, degree, weight
