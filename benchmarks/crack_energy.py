"""Fracture energy per crack area of the stretch + shear envelope, in mode I
and mode II, relative to the stretch criterion's G0 = 3 G s_c^2 delta.

    .venv/bin/python benchmarks/crack_energy.py [--k 1,2,3,5,10,20] [--n 120]

The same assumptions as G0 = 3 G s_c^2 delta (doc/fix_peri_unsat_fracture.md):
each bond is loaded alone, its work at break is (1/2) c r0 s_b^2 with s_b its
stretch when it breaks, and the two faces of the crack move rigidly (opening w
along the normal n in mode I, sliding w along t in the plane in mode II).  A
bond crossing the plane at polar angle phi from n and azimuth psi from t has,
with c = its direction cosine along the motion:

    stretch = w c / r0,  tangential strain = w sqrt(1 - c^2) / r0,
    breaks at w_b / r0 = 1 / sqrt(<c>^2 / s_c^2 + (1 - c^2) / gamma_c^2),

so (s_b / s_c)^2 = c^2 / (<c>^2 + (1 - c^2) / k^2), k = gamma_c / s_c, for
bonds in tension (c > 0) and k^2 c^2 / (1 - c^2) for bonds in compression
(their stored energy is lost when they break).  G / G0 is that ratio averaged
over the bonds that cross a unit area (weight xi^3 sin phi; Silling and Askari
2005).  Mode I: c = cos phi; mode II: c = sin phi cos psi.  Gauss-Legendre in
z, xi, phi, psi with n nodes each (the mode II integrand is nearly singular for
bonds almost parallel to the sliding; the table gives n and 2n).
"""

import argparse

import numpy as np
from numpy.polynomial.legendre import leggauss


def energy_ratios(k, n=120):
    """(G_I / G0, G_II / G0) of the envelope with gamma_c = k s_c."""
    x, w = leggauss(n)

    def nodes(a, b):
        return 0.5 * (b - a) * x + 0.5 * (b + a), 0.5 * (b - a) * w

    z, wz = nodes(0.0, 1.0)
    psi, wpsi = nodes(0.0, 2 * np.pi)
    num1 = num2 = den = 0.0
    for zi, wzi in zip(z, wz):
        xi, wxi = nodes(zi, 1.0)
        for xj, wxj in zip(xi, wxi):
            ph, wph = nodes(0.0, np.arccos(zi / xj))
            base = wzi * wxj * xj ** 3 * np.sin(ph) * wph
            den += 2 * np.pi * base.sum()
            c1 = np.cos(ph)
            num1 += 2 * np.pi * (base * k * k * c1 ** 2 / (k * k * c1 ** 2 + np.sin(ph) ** 2)).sum()
            c = np.sin(ph)[:, None] * np.cos(psi)[None, :]
            sb2 = np.where(c > 0, c ** 2 / (c ** 2 + (1 - c ** 2) / k ** 2),
                           k ** 2 * c ** 2 / (1 - c ** 2))
            num2 += (base[:, None] * sb2 * wpsi[None, :]).sum()
    return num1 / den, num2 / den


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--k", default="1,2,3,5,10,20")
    ap.add_argument("--n", type=int, default=60)
    a = ap.parse_args(argv)
    print(f"| gamma_c / s_c | G_I / G0 | G_II / G0 (n = {a.n}) | G_II / G0 (n = {2 * a.n}) |")
    print("|---|---|---|---|")
    for k in (float(v) for v in a.k.split(",")):
        g1, g2 = energy_ratios(k, a.n)
        _, g2b = energy_ratios(k, 2 * a.n)
        print(f"| {k:g} | {g1:.4f} | {g2:.3f} | {g2b:.3f} |")


if __name__ == "__main__":
    main()
