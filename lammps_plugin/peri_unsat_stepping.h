/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: the roles command peri/unsat/relax drives, by what they do and
   not by their style.  A fix takes a role by deriving from its interface
   (besides Fix); the relax command finds every fix that has a role and
   calls it only through these methods:

     PeriUnsatLoad       the load of a load step (fix suction/ramp,
                         fix peri/unsat/flow)
     PeriUnsatBreaking   bonds broken at accepted states
                         (fix peri/unsat/fracture)
     PeriUnsatAccepting  state committed at accepted states
                         (fix peri/unsat/friction)

   Every method is collective unless it says otherwise.  A role is never
   owned or deleted through its interface (LAMMPS' modify owns the fix).
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_STEPPING_H
#define PERI_UNSAT_STEPPING_H

#include "lmptype.h"

#include <string>

namespace LAMMPS_NS {

class PeriUnsatLoad {
 public:
  // start load step istep of nsteps (nsteps = 0: the load as it stands);
  // dt is the relax command's physical time per load step (0 if not
  // given).  Returns the load step number the table shows, or -1 if the
  // load does not count steps of its own.
  virtual int begin_step(int istep, int nsteps, double dt) = 0;
  // the load at fraction t (0 < t <= 1) of the way from the last accepted
  // load step to this one; only called with t < 1 if substeps() is true
  virtual void set_fraction(double t) = 0;
  virtual bool substeps() const = 0;        // set_fraction(t < 1) is meaningful
  virtual bool time_driven() const = 0;     // advances in physical time (needs dt)
  virtual double load_stress() = 0;         // largest isotropic stress it imposes now (S_r s under the paper's law)
  virtual double shown_suction() = 0;       // the suction of the table's row
  virtual void hold() = 0;                  // the relax command drives it from now on
  virtual void release() = 0;               // back to the user's run commands
  virtual const char *load_id() const = 0;  // the fix ID, for messages (not collective)

 protected:
  ~PeriUnsatLoad() = default;    // not owned through the role
};

class PeriUnsatBreaking {
 public:
  // accumulate the bond history of the current (accepted) state and, if
  // do_break, break the bonds past their criterion (all of them, or a band
  // of the most critical if not all_at_once); the number broken.  It leaves
  // the pair's state (compute_state) that of the current positions and bonds.
  // With screen, bonds that a bound keeps below their criterion since the
  // last evaluation without screen may be left out (all_at_once only; which
  // bonds break is the same, their history is accumulated where evaluated).
  // With current, the caller vouches that the pair's state is already that of
  // the current positions and bonds (a force evaluation there was the last
  // thing to change it), and it is not computed again; after breaks the pair
  // then follows only the bonds (its cache and family sums, sync_cache), and
  // its state is that of the next force evaluation
  virtual bigint evaluate(int do_break, int all_at_once, int screen, int current) = 0;
  // the largest criterion ratio of the intact bonds, without accepting
  virtual double peek() = 0;
  virtual bigint broken_total() const = 0;    // broken bonds in the system (not collective)
  // screened evaluations so far, the bonds they evaluated and the bonds
  // planned in them (global sums, not collective)
  virtual void screen_counts(bigint &checks, bigint &evaluated, bigint &planned) const = 0;

 protected:
  ~PeriUnsatBreaking() = default;    // not owned through the role
};

class PeriUnsatAccepting {
 public:
  virtual bigint commit() = 0;             // at every accepted state; the items changed
  virtual std::string summary() = 0;       // a line for the relax command's summary, or ""

 protected:
  ~PeriUnsatAccepting() = default;    // not owned through the role
};

}    // namespace LAMMPS_NS

#endif
