/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: internal fix PERI_UNSAT_DYNAMICS, created by command
   peri/unsat/relax for mode dynamic.  Explicit central-difference
   integration with adaptive damping (dynamic relaxation after Underwood
   1983 and Kilic and Madenci 2010):
     v^{n+1/2} = ((2 - c dt) v^{n-1/2} + 2 dt F^n / M) / (2 + c dt)
     x^{n+1}   = x^n + dt v^{n+1/2}
   with the damping c = 2 damp omega (damp in (0, 1], 1: the critical
   damping of that frequency) from the Rayleigh quotient of the last step,
     omega^2 = -(du . (F^n - F^{n-1})) / (du . M du),  du = dt v^{n-1/2},
   and the masses M_i either physical (rho_i V_i, dt from the stability
   bound) or fictitious (dt = 1, M_i from the stability bound, ADR).  The
   stability bound is the pair style's stiffness row bound k_i (block
   Gershgorin): dt = safety x 2 min_i sqrt(M_i / k_i).  With block masses
   (dt = 1) M_i is the 3x3 matrix D_i / (4 safety^2) of the pair's
   block-diagonal bound K <= diag(D_i), so 4 M - K is positive definite
   (stable) and a point is light in the directions its bonds do not
   stiffen.  The masses are made anew in the step after a check that
   broke bonds (at its force evaluation's state, for the points whose
   bonds or partners' families changed; the others keep theirs), at
   neighbour builds, and
   in any step in which a contact pair engages that their bound did not
   count (PairPeriUnsat::contacts_outside_bound).  Points of the
   pair's frozen types are held: they are not integrated, and a force on one
   (a frozen point that no fix setforce holds) is an error.  A check
   function given by watch() runs at the end of every N-th step of a run
   (and of its last step) and may end the run there.  Its per-atom array
   (7 columns) is the stiffness bound of the current masses: the row bound
   k_i, then the block bound D_i (xx yy zz xy xz yz; 0 without mass block),
   each with the base's springs, before the scaling by 1/(4 safety^2).  Not
   for users' inputs.
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_FIX_DYNAMICS_H
#define PERI_UNSAT_FIX_DYNAMICS_H

#include "fix.h"

#include <functional>
#include <vector>

namespace LAMMPS_NS {

class FixPeriUnsatDynamics : public Fix {
 public:
  FixPeriUnsatDynamics(class LAMMPS *, int, char **);
  ~FixPeriUnsatDynamics() override;
  int setmask() override;
  void init() override;
  void setup(int) override;
  void initial_integrate(int) override;
  void final_integrate() override;
  void end_of_step() override;
  void post_run() override;
  double memory_usage() override;

  enum Mass { ADR = 0, BLOCK, PHYSICAL, NMASS };
  static const char *const MASS_NAMES[NMASS];    // the keyword value of each, by Mass
  // masses: ADR (scalar, dt = 1), BLOCK (3x3, dt = 1) or PHYSICAL (rho V);
  // safety in (0, 1]; damp in (0, 1], the damping's share of 2 omega
  void configure(int mass_kind, double safety, double damp);
  // masses and time step from the stiffness bound of the current state (the
  // pair's state must be that of the current positions and bonds, as a
  // force evaluation leaves it).  Collective.
  void update_mass();
  // after bonds broke (the pair following only the bonds): points left
  // without an intact bond stop, and the masses are made anew in the next
  // step, at the state of its force evaluation, which takes the pair's
  // stiffness bound along; that step keeps the damping (the force jump of
  // the breaks is not a stiffness).  Not collective.
  void masses_after_breaks();
  // largest |F| the current motion would carry at its turning point,
  // max_i M_i omega |v_i| (force units, comparable with the force tolerance).
  // Collective.
  double motion_force();

  // during the next runs, check() at the end of every n-th step of a run
  // (counted from its first step) and of its last step; a nonzero return
  // ends the run after that step, with the energy and virial of the state
  // tallied as LAMMPS does at a run's last step.  unwatch() stops it.
  void watch(int n, std::function<int()> check);
  void unwatch();
  // 1 if the last run was ended by the check (not by its length or a timeout)
  int ended_by_check() const { return ended; }

  static int creating;    // 1 while peri/unsat/relax creates it (the only way to)

  double dt;          // time step (1 for fictitious masses)
  double omega;       // last positive frequency estimate of the damped motion
  bigint nrenew = 0;  // masses made anew in a step for a contact their bound left out

 private:
  int kind;
  double safety, damp;
  double *mass, *kbound;
  double *mblock, *minv;    // BLOCK: M_i and M_i^-1 (6 per atom: xx yy zz xy xz yz)
  // per-atom output: the bound the masses came from (k_i, D_i; 7 per atom)
  double **bound_out;
  int nmax;
  int skip;            // 1: the next step keeps the current damping
  int renew;           // 1: the next step makes the masses anew (masses_after_breaks)
  double c;            // damping coefficient
  double a_prev, b_prev;    // du . F^{n-1} and du . M du of the last step
  class PairPeriUnsat *pair;
  // local atoms of the group that move, and those of frozen types (held),
  // as of the last update_mass (atoms keep their indices until a neighbour
  // build, after which update_mass runs first)
  std::vector<int> moving, held;
  int check_every = 0;    // watch(): steps between checks, 0 without
  std::function<int()> checker;
  int ended = 0;     // what the check returned when it ended the last run
  int forced = 0;    // 1 while the run is ended by a forced timeout of ours
  void tally_energy();
  void sort_atoms();
  int unheld() const;
  void refuse_unheld(int i);
  void start_motion();
  void stop_isolated();
  void block_masses(double kmean);
  void velocity_update(double c1, double c2);
};

}    // namespace LAMMPS_NS

#endif
