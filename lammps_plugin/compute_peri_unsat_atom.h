/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: compute peri/unsat/atom
   Per-atom array for dumps: 1 suction s (Pa), 2 degree of saturation S_r,
   3 suction stress S_r s (Pa), 4 dilatation theta, 5 damage,
   6 weighted volume m (m^5 for omega = 1/r0), 7 the stiffness row bound
   k_i of the current positions (N/m; see pair_style peri/unsat).
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_COMPUTE_ATOM_H
#define PERI_UNSAT_COMPUTE_ATOM_H

#include "compute.h"

namespace LAMMPS_NS {

class ComputePeriUnsatAtom : public Compute {
 public:
  ComputePeriUnsatAtom(class LAMMPS *, int, char **);
  ~ComputePeriUnsatAtom() override;
  void init() override;
  void compute_peratom() override;
  double memory_usage() override;

 private:
  int nmax;
  double **values;
  int nkb;
  double *kb;
  class PairPeriUnsat *pair;
};

}    // namespace LAMMPS_NS

#endif
