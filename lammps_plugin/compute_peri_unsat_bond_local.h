/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: compute peri/unsat/bond/local [broken]
   One row per bond of pair_style peri/unsat with both atoms in the group,
   each bond once (on the rank owning its lower-tag atom), intact or broken:
     1 tag of atom i (the lower), 2 tag of atom j, 3 intact (1) or broken (0),
     4 mechanical stretch e_m / r0 at the last accepted state,
     5 bond work at the last accepted state (J/m^6), 6 reference length r0 (m),
     7 current length |y_j - y_i| (m).  With 'broken', the broken bonds only.
   For dump local / write_dump local, as LAMMPS' compute bond/local.
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_COMPUTE_BOND_LOCAL_H
#define PERI_UNSAT_COMPUTE_BOND_LOCAL_H

#include "compute.h"

namespace LAMMPS_NS {

class ComputePeriUnsatBondLocal : public Compute {
 public:
  ComputePeriUnsatBondLocal(class LAMMPS *, int, char **);
  ~ComputePeriUnsatBondLocal() override;
  void init() override;
  void compute_local() override;
  double memory_usage() override;

 private:
  int nmax, only_broken;
  double **values;
  class PairPeriUnsat *pair;
  int count(int fill);
};

}    // namespace LAMMPS_NS

#endif
