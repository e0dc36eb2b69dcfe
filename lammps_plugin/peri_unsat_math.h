/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: shared closed-form pieces of the model, used by every style.
   Equations: paper section 2 (LPS solid, van Genuchten curve) and
   doc/model.md (our departures from the paper).
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_MATH_H
#define PERI_UNSAT_MATH_H

#include <cmath>

namespace PeriUnsat {

// influence function omega(r0) choices (pair_style keyword "influence")
enum Influence { INF_INVERSE = 0, INF_UNIT = 1, INF_GAUSSIAN = 2 };

// log of the van Genuchten factor [1 + (s/sa)^n]^(-m), m = 1 - 1/n, s > 0, in a
// form that cannot overflow: for s > sa, (s/sa)^n is never formed
//   log t = -m [n log(s/sa) + log1p((s/sa)^-n)]
static inline double log_vg_factor(double s, double sa, double n)
{
  const double m = 1.0 - 1.0 / n, x = s / sa;
  if (x <= 1.0) return -m * std::log1p(std::pow(x, n));
  return -m * (n * std::log(x) + std::log1p(std::pow(x, -n)));
}

// van Genuchten degree of saturation (paper eq. 13 with m = 1 - 1/n):
//   S_r = S1 + (S2 - S1) [1 + (s/sa)^n]^(-(1 - 1/n)),  s >= 0 in Pa
static inline double van_genuchten(double s, double sa, double n, double s1, double s2)
{
  if (s <= 0.0) return s2;
  return s1 + (s2 - s1) * std::exp(log_vg_factor(s, sa, n));
}

// suction stress S_r(s) s without overflow or underflow at any finite s: the
// product (S2 - S1) s t is formed as exp(log s + log t); for n = 2 it levels
// off at (S2 - S1) sa as s grows
static inline double suction_stress(double s, double sa, double n, double s1, double s2)
{
  if (s <= 0.0) return 0.0;
  return s1 * s + (s2 - s1) * std::exp(std::log(s) + log_vg_factor(s, sa, n));
}

// eigenvalues of a symmetric 3x3 matrix A (row-major), descending: the closed
// form of Smith (1961), from the trace, the deviator's norm and its determinant
static inline void sym3_eigenvalues(const double *A, double ev[3])
{
  const double p1 = A[1] * A[1] + A[2] * A[2] + A[5] * A[5];
  const double q = (A[0] + A[4] + A[8]) / 3.0;
  const double d0 = A[0] - q, d1 = A[4] - q, d2 = A[8] - q;
  const double p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1;
  if (!(p2 > 0.0)) {    // a multiple of the identity
    ev[0] = ev[1] = ev[2] = q;
    return;
  }
  const double p = std::sqrt(p2 / 6.0);
  const double b0 = d0 / p, b4 = d1 / p, b8 = d2 / p, b1 = A[1] / p, b2 = A[2] / p,
               b5 = A[5] / p;
  double r = 0.5 * (b0 * (b4 * b8 - b5 * b5) - b1 * (b1 * b8 - b5 * b2) + b2 * (b1 * b5 - b4 * b2));
  r = r < -1.0 ? -1.0 : (r > 1.0 ? 1.0 : r);
  const double phi = std::acos(r) / 3.0;
  ev[0] = q + 2.0 * p * std::cos(phi);
  ev[2] = q + 2.0 * p * std::cos(phi + 2.0943951023931957);    // + 2 pi / 3
  ev[1] = 3.0 * q - ev[0] - ev[2];
}

// symmetric 3x3 matrices packed as (xx, yy, zz, xy, xz, yz)
// out = M v
static inline void sym6_times(const double *m, const double *v, double *out)
{
  out[0] = m[0] * v[0] + m[3] * v[1] + m[4] * v[2];
  out[1] = m[3] * v[0] + m[1] * v[1] + m[5] * v[2];
  out[2] = m[4] * v[0] + m[5] * v[1] + m[2] * v[2];
}

// M += a u u^T + b I
static inline void sym6_add(double *m, double a, const double *u, double b)
{
  m[0] += a * u[0] * u[0] + b;
  m[1] += a * u[1] * u[1] + b;
  m[2] += a * u[2] * u[2] + b;
  m[3] += a * u[0] * u[1];
  m[4] += a * u[0] * u[2];
  m[5] += a * u[1] * u[2];
}

// inv = M^-1 by cofactors; returns det M (inv is not set unless det > 0)
static inline double sym6_inverse(const double *m, double *inv)
{
  const double A = m[1] * m[2] - m[5] * m[5], B = m[0] * m[2] - m[4] * m[4],
               C = m[0] * m[1] - m[3] * m[3], D = m[4] * m[5] - m[3] * m[2],
               E = m[3] * m[5] - m[1] * m[4], F = m[3] * m[4] - m[0] * m[5];
  const double det = m[0] * A + m[3] * D + m[4] * E;
  if (det > 0.0) {
    inv[0] = A / det;
    inv[1] = B / det;
    inv[2] = C / det;
    inv[3] = D / det;
    inv[4] = E / det;
    inv[5] = F / det;
  }
  return det;
}

// the dimensions a set of bond vectors spans: the eigenvalues of their shape
// tensor K = sum w xi xi^T above tol times the largest (0 for K = 0)
static inline int spanned_dimensions(const double *K, double tol)
{
  double ev[3];
  sym3_eigenvalues(K, ev);
  if (!(ev[0] > 0.0)) return 0;
  int n = 0;
  for (double e : ev)
    if (e > tol * ev[0]) n++;
  return n;
}

// omega(r0) for a bond of reference length r0 in a horizon delta
static inline double influence(int kind, double r0, double delta)
{
  if (kind == INF_UNIT) return 1.0;
  if (kind == INF_GAUSSIAN) return std::exp(-(r0 * r0) / (delta * delta));
  return 1.0 / r0;
}

// partial-volume factor nu of a neighbour whose cell is cut by the horizon
// surface; the linear rule of LAMMPS PERI with lattice spacing lc (lc <= 0: off)
static inline double partial_volume(double r0, double delta, double lc)
{
  if (lc <= 0.0) return 1.0;
  const double half = 0.5 * lc;
  if (std::fabs(r0 - delta) <= half) return (delta + half - r0) / lc;
  return 1.0;
}

// 3x3 matrices stored row-major in double[9]

// inverse of a (returns 0 if |det| <= tol * scale^3, scale the mean |diagonal|)
static inline int inverse3(const double *a, double *inv, double tol)
{
  const double c00 = a[4] * a[8] - a[5] * a[7], c01 = a[5] * a[6] - a[3] * a[8],
               c02 = a[3] * a[7] - a[4] * a[6];
  const double det = a[0] * c00 + a[1] * c01 + a[2] * c02;
  const double scale = (std::fabs(a[0]) + std::fabs(a[4]) + std::fabs(a[8])) / 3.0;
  if (!(std::fabs(det) > tol * scale * scale * scale)) return 0;
  const double r = 1.0 / det;
  inv[0] = c00 * r;
  inv[1] = (a[2] * a[7] - a[1] * a[8]) * r;
  inv[2] = (a[1] * a[5] - a[2] * a[4]) * r;
  inv[3] = c01 * r;
  inv[4] = (a[0] * a[8] - a[2] * a[6]) * r;
  inv[5] = (a[2] * a[3] - a[0] * a[5]) * r;
  inv[6] = c02 * r;
  inv[7] = (a[1] * a[6] - a[0] * a[7]) * r;
  inv[8] = (a[0] * a[4] - a[1] * a[3]) * r;
  return 1;
}

// rotation R of the polar decomposition F = R U (det F > 0), by Newton's
// iteration R <- (R + R^-T) / 2 (Higham 1986), which converges quadratically
// at a rate set by the stretch U alone, whatever the rotation.  Returns 0 if
// det F <= 0 or the iteration does not settle.
static inline int polar_rotation(const double *F, double *R)
{
  for (int k = 0; k < 9; k++) R[k] = F[k];
  double inv[9];
  for (int it = 0; it < 100; it++) {
    if (!inverse3(R, inv, 1e-300)) return 0;
    const double det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
        R[2] * (R[3] * R[7] - R[4] * R[6]);
    if (!(det > 0.0)) return 0;
    double change = 0.0;
    for (int a = 0; a < 3; a++)
      for (int b = 0; b < 3; b++) {
        const double next = 0.5 * (R[3 * a + b] + inv[3 * b + a]);    // (R + R^-T) / 2
        const double d = std::fabs(next - R[3 * a + b]);
        if (d > change) change = d;    // fmax without its library call (d is never NaN here
                                       // unless R is, which inverse3 has refused)
        R[3 * a + b] = next;
      }
    if (change < 1e-14) return 1;    // R's entries are O(1): round-off level
  }
  return 0;
}

}    // namespace PeriUnsat

#endif
