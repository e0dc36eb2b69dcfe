/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: command peri/unsat/relax
   Load stepping: each load step starts every load (fix suction/ramp, fix
   peri/unsat/flow: the PeriUnsatLoad role), relaxes and breaks bonds by the
   chosen mode (a RelaxMode strategy, peri_unsat_relax_modes.h: staggered,
   single, dynamic), commits the accepted state and prints one table row.
   This class owns the step loop, the table, the totals and the services the
   modes share (relaxation by LAMMPS' minimize, sub-steps, bond checks).
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_RELAX_H
#define PERI_UNSAT_RELAX_H

#include "command.h"

#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace LAMMPS_NS {

class PeriUnsatLoad;
class PeriUnsatBreaking;
class PeriUnsatAccepting;
class RelaxMode;

class RelaxPeriUnsat : public Command {
 public:
  RelaxPeriUnsat(class LAMMPS *lmp);
  ~RelaxPeriUnsat() override;
  void command(int, char **) override;

  // ---- what the modes share -------------------------------------------
  enum Stop { CONVERGED = 0, MAXITER, MAXEVAL, TIMEOUT, STALLED, BUDGET };
  static const char *stop_text(int);

  struct MinStats {
    bigint iters = 0, evals = 0;
    double fnorm = 0.0;
    int stop = CONVERGED;          // why the last relaxation stopped
    std::string lines_tried;       // line searches used by the last relaxation
  };
  struct Totals {
    bigint iters = 0, evals = 0, broken = 0, nbisect = 0;
    int passes = 0, unconv = 0, capped = 0, nrun = 0, stopped_at = -1, nwarm = 0;
  };
  // one load step in progress
  struct Step {
    int istep = 0, kshow = 0, passes = 0, cap = 0, nsub = 0;
    MinStats st;
    bigint broken = 0;
    double t0 = 0.0, tnote = 0.0, sigall = 0.0, fload = 0.0, ftol_abs = 0.0;
    // fload: the force scale of the load, ftol_abs = ftol x fload
  };

  // settings common to every mode (parse)
  int nsteps = 0;
  double dstress = 0.0;   // > 0: sub-steps raise the suction stress S_r s by at most this
  double flow_dt = 0.0;   // > 0: each load step advances the time-driven loads by this time
  int max_passes = 1000;
  double ftol_rel = 1.0e-6;
  bigint budget = -1;     // force evaluations per load step; < 0: 10 x maxeval
  Totals tot;

  class PairPeriUnsat *pair = nullptr;
  class FixPeriUnsatRelaxState *state = nullptr;
  std::vector<PeriUnsatLoad *> loads;
  std::vector<PeriUnsatBreaking *> breakers;
  std::vector<PeriUnsatAccepting *> accepting;

  // the load at fraction t of this load step, its force tolerances, the warm start
  void set_load(Step &, double t);
  void state_accept(const Step &);    // a sub-step's state joins the warm-start history
  // equal sub-steps (dstress; one without it), each settled by settle(sp)
  void equal_substeps(Step &, const std::function<void(Step &)> &settle);
  void relax(double ftol_abs, bigint evals_left, MinStats &);    // minimize, line fallback
  // every breaking fix, at the current state (screen, current: see PeriUnsatBreaking)
  bigint break_bonds(int all_at_once, int screen = 0, int current = 0);
  double peek_bonds();                    // the largest criterion ratio, nothing broken
  void commit_accepted();                 // every accepting fix, at an accepted state
  double force_norm_max();
  void quietly(const std::string &cmd);
  int timed_out();
  void progress_note(double &tlast, const std::function<std::string(double)> &text);
  void sub_step_note(const Step &, const std::string &where, bigint broken);
  bool can_substep() const;               // every load can take fractions of a step
  double step_cap() const { return dmax; }    // largest move of a point in one trial step

 private:
  // settings of the relaxations (parse)
  int maxiter = 20000;
  int maxeval = 50000;
  int stop_unconverged = 1;
  int warm = 1;           // start each load step from the extrapolated displacement
  double dmax = -1.0;     // < 0: 1% of the mean point spacing
  int verbose = 0;
  std::string line = "forcezero";
  int every = 0;
  std::vector<std::string> every_cmds;
  double progress_every = 10.0;    // seconds between progress lines within a load step
  std::unique_ptr<RelaxMode> mode;

  double vbar = 0.0, spacing = 0.0, area = 0.0, kmax = 0.0;

  double current_load();
  int history_matches();
  void parse(int, char **);
  void check_system();
  void setup_styles();
  void setup_scales();
  void print_header();
  int load_step(int istep);    // 1: the load stepping stops here
  int finish_step(Step &);
  void print_summary();
  void minimize(double ftol_abs, const std::string &ls, bigint evalcap, MinStats &);
  int stress_substeps();
};

}    // namespace LAMMPS_NS

#endif
