/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: fix suction/ramp
   Sets the matric suction of its group to s_start + (s_end - s_start) k/N
   at load step k = 0..N.  k advances by one at the start of every run or
   minimize after the first, or follows an equal-style variable (keyword step).
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_FIX_SUCTION_RAMP_H
#define PERI_UNSAT_FIX_SUCTION_RAMP_H

#include "fix.h"
#include "peri_unsat_stepping.h"

namespace LAMMPS_NS {

class FixSuctionRamp : public Fix, public PeriUnsatLoad {
 public:
  FixSuctionRamp(class LAMMPS *, int, char **);
  ~FixSuctionRamp() override;
  int setmask() override;
  void init() override;
  void setup_pre_force(int) override;
  void pre_force(int) override {}
  void min_pre_force(int) override {}
  double compute_vector(int) override;
  void write_restart(FILE *) override;
  void restart(char *) override;

  double current_suction() const;    // s at the current load step (Pa)

  // command peri/unsat/relax drives the load step directly while it runs
  int step() const { return kstep; }
  int last_step() const { return nsteps; }
  // hold k (0..N) for the following run/minimize commands; with frac < 1 the
  // load is that fraction of the way from step k - 1 to step k (sub-steps)
  void set_step(int k, double frac = 1.0);
  void release() override;    // back to counting run/minimize commands from k

  // the load role (peri_unsat_stepping.h): step k + 1 of the ramp, in
  // fractions of the way from k
  int begin_step(int istep, int nsteps, double dt) override;
  void set_fraction(double t) override { set_step(ktarget, t); }
  bool substeps() const override { return true; }
  bool time_driven() const override { return false; }
  double load_stress() override { return compute_vector(3); }
  double shown_suction() override { return current_suction(); }
  void hold() override {}
  const char *load_id() const override { return id; }

 private:
  double s_start, s_end;    // suction at k = 0 and k = N (Pa)
  int nsteps;               // N, number of load steps
  int kstep;                // current load step k
  int ktarget;              // the load step peri/unsat/relax is heading for
  double kfrac;             // fraction of the way from k - 1 to k (1 but within sub-steps)
  int nsetup;               // run/minimize commands seen so far
  int external;             // 1 while peri/unsat/relax sets k
  int load_checked;         // 1 once the first load was checked against a restart's suction
  void check_restart_load(double s);
  char *varname;            // equal-style variable giving k, or nullptr
  int ivar;
  int sr_type;              // atom type whose van Genuchten curve the thermo output uses
  class PairPeriUnsat *pair;
  class FixPeriUnsatSuction *fix_suction;
};

}    // namespace LAMMPS_NS

#endif
