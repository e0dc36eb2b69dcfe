/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: command peri/unsat/relax
   Load stepping: advance every fix suction/ramp by one load step, relax
   with LAMMPS' minimize, evaluate fix peri/unsat/fracture at the converged
   state, break, relax again, until a converged state breaks no bond
   (staggered) or once per load step (single); or relax by damped explicit
   dynamics with bond checks during the run until a settled state breaks no
   bond (dynamic).  One line per load step.
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_RELAX_H
#define PERI_UNSAT_RELAX_H

#include "command.h"

#include <functional>
#include <string>
#include <vector>

namespace LAMMPS_NS {

class RelaxPeriUnsat : public Command {
 public:
  RelaxPeriUnsat(class LAMMPS *lmp) : Command(lmp) {}
  void command(int, char **) override;

 private:
  int staggered = 1;
  int dynamic = 0;        // mode dynamic: damped explicit dynamics, bonds checked during the run
  int check = 10;         // dynamic: steps between bond checks
  int physical_mass = 0;  // dynamic: 1 = rho V and the stable dt, 0 = fictitious masses (ADR)
  double safety = 0.9;    // dynamic: fraction of the stable time step
  double dstress = 0.0;   // > 0: sub-steps raise the suction stress S_r s by at most this
  double flow_dt = 0.0;   // > 0: each load step advances the flow fixes by this time
  int max_passes = 1000;
  double ftol_rel = 1.0e-6;
  double ftol_pass = -1.0;    // relative tolerance of passes after a break (< 0: = ftol)
  int maxiter = 20000;
  int maxeval = 50000;
  bigint budget = -1;     // force evaluations per load step; < 0: 10 x maxeval
  int stop_unconverged = 1;
  int warm = 1;
  double adapt = 0.0;     // > 0: sub-step while a bond would pass 1 + adapt of its criterion
  int adapt_levels = 6;   // at most 2^levels sub-steps of one load step          // start each load step from the extrapolated displacement
  double dmax = -1.0;    // < 0: 1% of the mean point spacing
  int verbose = 0;
  std::string line = "forcezero";
  int every = 0;
  std::vector<std::string> every_cmds;
  double progress_every = 10.0;    // seconds between progress lines within a load step

  class PairPeriUnsat *pair = nullptr;
  class FixPeriUnsatRelaxState *state = nullptr;
  class FixPeriUnsatDynamics *dyn = nullptr;
  std::vector<class FixPeriUnsatFriction *> frictions;
  double current_load();
  int history_matches();

  enum Stop { CONVERGED = 0, MAXITER, MAXEVAL, TIMEOUT, STALLED, BUDGET };
  static const char *stop_text(int);

  struct MinStats {
    bigint iters = 0, evals = 0;
    double fnorm = 0.0;
    int stop = CONVERGED;          // why the last relaxation stopped
    std::string lines_tried;       // line searches used by the last relaxation
  };
  // what command() drives and the scales it works in (setup_styles, setup_scales)
  std::vector<class FixSuctionRamp *> ramps;
  std::vector<class FixPeriUnsatFracture *> fractures;
  std::vector<class FixPeriUnsatFlow *> flows;
  int nsteps = 0;
  double vbar = 0.0, spacing = 0.0, area = 0.0, kmax = 0.0;
  struct Totals {
    bigint iters = 0, evals = 0, broken = 0, nbisect = 0;
    int passes = 0, unconv = 0, capped = 0, nrun = 0, stopped_at = -1, nwarm = 0;
  } tot;
  // one load step in progress
  struct Step {
    int istep = 0, kshow = 0, passes = 0, cap = 0, nsub = 0;
    std::vector<int> knext;
    MinStats st;
    bigint broken = 0;
    double t0 = 0.0, tnote = 0.0, sigall = 0.0, ftol_abs = 0.0, ftol_loose = 0.0;
  };
  void setup_styles();
  void setup_scales();
  void print_header();
  int load_step(int istep);    // 1: the load stepping stops here
  void set_load(Step &, double t);
  void break_relax(Step &, bool relaxed);
  void equal_substeps(Step &);
  void adaptive_substeps(Step &);
  int finish_step(Step &);
  void print_summary();
  void parse(int, char **);
  void check_system();
  void minimize(double ftol_abs, const std::string &ls, bigint evalcap, MinStats &);
  void relax(double ftol_abs, bigint evals_left, MinStats &);
  double force_norm_max();
  void run_dynamics(int nsteps, int pre);
  void quietly(const std::string &cmd);
  int timed_out();
  void progress_note(double &tlast, const std::function<std::string(double)> &text);
  void base_slip();
  int stress_substeps(const std::vector<class FixSuctionRamp *> &, const std::vector<int> &);
  void dynamic_relax(Step &);
};

}    // namespace LAMMPS_NS

#endif
