/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: internal fix PERI_UNSAT_SUCTION, created by pair_style peri/unsat.
   Owns the per-atom matric suction s_i >= 0 (Pa in SI, pressure units of the
   input), the load the pair style turns into the suction stress S_r(s) s.
   Fix suction/ramp (uniform drying) or a flow fix writes it; the pair, the
   fracture fix, the relax command and compute peri/unsat/atom read it.  It
   migrates with atoms, is written to restart files, and is dumpable as the
   per-atom vector f_PERI_UNSAT_SUCTION.
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_FIX_SUCTION_H
#define PERI_UNSAT_FIX_SUCTION_H

#include "fix_peri_unsat_peratom.h"

namespace LAMMPS_NS {

class FixPeriUnsatSuction : public FixPeriUnsatPerAtom {
 public:
  FixPeriUnsatSuction(class LAMMPS *, int, char **);
  int setmask() override { return 0; }
  void write_restart(FILE *) override;
  void restart(char *) override;

  double *suction;    // s_i of local atoms
  int restored;       // 1 when the values came from a restart file

 private:
  void arrays_grown() override { vector_atom = suction; }
};

}    // namespace LAMMPS_NS

#endif
