"""Independent NumPy model of the suction-loaded LPS solid (tests only).

Written from the equations in doc/model.md, vectorised over bonds, sharing no
code with the plugin.  Bonds are all pairs with 0 < |X_j - X_i| < delta.
"""

from __future__ import annotations

import numpy as np


def van_genuchten(s, sa=20e3, n=2.0, s1=0.0, s2=1.0):
    s = np.maximum(np.asarray(s, dtype=float), 0.0)
    return s1 + (s2 - s1) * (1.0 + (s / sa) ** n) ** (-(1.0 - 1.0 / n))


class LPSReference:
    """E(Y) and F(Y) = -dE/dY for points X with volumes V (one material)."""

    def __init__(self, X, V, K, G, delta, influence="inverse", lc=0.0, vg=(20e3, 2.0, 0.0, 1.0)):
        X = np.asarray(X, float)
        n = len(X)
        self.n, self.X, self.V = n, X, np.asarray(V, float)
        self.K = np.broadcast_to(np.asarray(K, float), (n,)).copy()
        self.G = np.broadcast_to(np.asarray(G, float), (n,)).copy()
        self.vg = vg
        d = X[None, :, :] - X[:, None, :]
        r0 = np.sqrt((d**2).sum(-1))
        I, J = np.nonzero((r0 < delta) & (r0 > 0))
        self.I, self.J, self.r0 = I, J, r0[I, J]
        if influence == "inverse":
            self.omega = 1.0 / self.r0
        elif influence == "unit":
            self.omega = np.ones_like(self.r0)
        else:
            self.omega = np.exp(-self.r0**2 / delta**2)
        self.nu = np.ones_like(self.r0)
        if lc > 0:
            near = np.abs(self.r0 - delta) <= 0.5 * lc
            self.nu[near] = (delta + 0.5 * lc - self.r0[near]) / lc
        self.w = self.omega * self.nu * self.V[J]          # omega nu V_j per bond
        self.m = np.bincount(I, self.w * self.r0**2, minlength=n)
        keys = I * n + J
        self.rev = np.searchsorted(keys, J * n + I)         # index of bond (j, i)
        assert np.all(keys[self.rev] == J * n + I)

    def evaluate(self, Y, s=0.0, intact=None):
        """Return (E, F, theta) for current positions Y and per-atom suction s."""
        I, J, r0, w, m = self.I, self.J, self.r0, self.w, self.m
        n = self.n
        ok = np.ones(len(I), bool) if intact is None else np.asarray(intact, bool)
        s = np.broadcast_to(np.asarray(s, float), (n,))
        sig = van_genuchten(s, *self.vg) * s
        dy = Y[J] - Y[I]
        r = np.sqrt((dy**2).sum(-1))
        e = r - r0
        wk = w * ok
        theta = 3.0 / m * np.bincount(I, wk * r0 * e, minlength=n)
        ed = e - theta[I] * r0 / 3.0
        dev = np.bincount(I, wk * ed**2, minlength=n)
        W = 0.5 * self.K * theta**2 + 7.5 * self.G / m * dev + sig * theta
        E = float((self.V * W).sum())
        # dW_i/de_ij = nu V_j t_ij, with the intact weighted volume entering
        # through D_i = sum omega e^d r0 nu V_j
        D = np.bincount(I, wk * ed * r0, minlength=n)
        t = self.omega * (3.0 / m[I] * r0 * (self.K[I] * theta[I] + sig[I])
                          + 15.0 * self.G[I] / m[I] * (ed - r0 * D[I] / m[I]))
        fb = ok * self.nu * self.V[I] * self.V[J] * (t + t[self.rev]) / r
        F = np.zeros((n, 3))
        np.add.at(F, I, fb[:, None] * dy)
        return E, F, theta


def hand_forces(X, Y, V, K, G, delta, s=0.0, sa=20e3, nvg=2.0):
    """Plain-loop forces from the issue's formulas (all bonds intact, omega = 1/r0)."""
    n = len(X)
    Sr = lambda x: (1.0 + (x / sa) ** nvg) ** (-(1.0 - 1.0 / nvg)) if x > 0 else 1.0
    s = [s] * n if np.isscalar(s) else list(s)
    fam = [[j for j in range(n) if j != i and np.linalg.norm(X[j] - X[i]) < delta] for i in range(n)]
    r0 = lambda i, j: np.linalg.norm(X[j] - X[i])
    ext = lambda i, j: np.linalg.norm(Y[j] - Y[i]) - r0(i, j)
    m = [sum(1.0 / r0(i, j) * r0(i, j) ** 2 * V[j] for j in fam[i]) for i in range(n)]
    th = [3.0 / m[i] * sum(1.0 / r0(i, j) * r0(i, j) * ext(i, j) * V[j] for j in fam[i]) for i in range(n)]

    def t(i, j):
        om, x = 1.0 / r0(i, j), r0(i, j)
        ed = ext(i, j) - th[i] * x / 3.0
        return 3.0 / m[i] * om * x * (K * th[i] + Sr(s[i]) * s[i]) + 15.0 * G / m[i] * om * ed

    F = np.zeros((n, 3))
    for i in range(n):
        for j in fam[i]:
            u = (Y[j] - Y[i]) / np.linalg.norm(Y[j] - Y[i])
            F[i] += V[i] * V[j] * (t(i, j) + t(j, i)) * u
    return F
