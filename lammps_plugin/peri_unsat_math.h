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

}    // namespace PeriUnsat

#endif
