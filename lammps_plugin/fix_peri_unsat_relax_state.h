/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: internal fix PERI_UNSAT_RELAX_STATE, created by command
   peri/unsat/relax.  Holds what the load stepping needs from one accepted
   state to the next: per atom, the position x_k of the last accepted state
   and the displacement increment d_k = x_k - x_{k-1} that led to it; globally
   the loads (suction stress) of those two states.  The next load step starts
   from the extrapolation x_k + d_k (L - L_k)/(L_k - L_{k-1}) (warm start).
   Migrates with atoms and is written to restart files, so a restarted run
   continues exactly as an uninterrupted one.
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_FIX_RELAX_STATE_H
#define PERI_UNSAT_FIX_RELAX_STATE_H

#include "fix_peri_unsat_peratom.h"

namespace LAMMPS_NS {

class FixPeriUnsatRelaxState : public FixPeriUnsatPerAtom {
 public:
  FixPeriUnsatRelaxState(class LAMMPS *, int, char **);
  int setmask() override { return 0; }
  void write_restart(FILE *) override;
  void restart(char *) override;

  // record the current positions as an accepted state at load L
  void accept(double load);
  // move atoms to the extrapolated state for load L; returns 1 if moved.
  // Atoms without an intact bond in `bonds` (may be nullptr: every atom
  // follows) have no bond to follow and stay where they are.
  int extrapolate(double load, const class FixPeriUnsatBonds *bonds = nullptr);
  // forget the history (e.g. after an unconverged step)
  void reset() { nstates = 0; }

  const double *last_position(int i) const { return xlast[i]; }

  int nstates;          // accepted states recorded (0, 1 or 2+)

 private:
  double **xlast;       // x of the last accepted state
  double **dlast;       // increment x_k - x_{k-1}
  double load_last, load_prev;
  void init_atom(int) override;    // a new atom's last position is where it is
};

}    // namespace LAMMPS_NS

#endif
