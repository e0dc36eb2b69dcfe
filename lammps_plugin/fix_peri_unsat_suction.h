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

#include "fix.h"

namespace LAMMPS_NS {

class FixPeriUnsatSuction : public Fix {
 public:
  FixPeriUnsatSuction(class LAMMPS *, int, char **);
  ~FixPeriUnsatSuction() override;
  int setmask() override { return 0; }

  void grow_arrays(int) override;
  void copy_arrays(int, int, int) override;
  void set_arrays(int) override;
  int pack_exchange(int, double *) override;
  int unpack_exchange(int, double *) override;
  void write_restart(FILE *) override;
  void restart(char *) override;
  int pack_restart(int, double *) override;
  void unpack_restart(int, int) override;
  int size_restart(int) override { return 2; }
  int maxsize_restart() override { return 2; }
  double memory_usage() override;

  double *suction;    // s_i of local atoms
  int restored;       // 1 when the values came from a restart file

 private:
  int nmax;
};

}    // namespace LAMMPS_NS

#endif
