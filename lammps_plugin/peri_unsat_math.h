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

// van Genuchten degree of saturation (paper eq. 13 with m = 1 - 1/n):
//   S_r = S1 + (S2 - S1) [1 + (s/sa)^n]^(-(1 - 1/n)),  s >= 0 in Pa
static inline double van_genuchten(double s, double sa, double n, double s1, double s2)
{
  if (s <= 0.0) return s2;
  const double m = 1.0 - 1.0 / n;
  return s1 + (s2 - s1) * std::pow(1.0 + std::pow(s / sa, n), -m);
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
