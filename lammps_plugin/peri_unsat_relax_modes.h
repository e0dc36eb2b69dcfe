/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: the modes of command peri/unsat/relax, one strategy class
   each.  A mode takes one load step from its start to an accepted state:
   it relaxes, breaks bonds and commits, using the services of
   RelaxPeriUnsat.  It owns its own keywords.

     staggered   relax to equilibrium, break, relax again, until an
                 equilibrium breaks no bond (quasi-static)
     single      relax to equilibrium, break once (quasi-static)
     dynamic     damped explicit dynamics with bond checks during the run,
                 until a settled state breaks no bond

   A new mode is a class here and a line in the registry
   (peri_unsat_relax_modes.cpp).
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_RELAX_MODES_H
#define PERI_UNSAT_RELAX_MODES_H

#include "peri_unsat_relax.h"
#include "pointers.h"

#include <memory>
#include <string>
#include <vector>

namespace LAMMPS_NS {

class RelaxMode : protected Pointers {
 public:
  RelaxMode(class LAMMPS *lmp, RelaxPeriUnsat &run) : Pointers(lmp), run(run) {}
  virtual ~RelaxMode() = default;
  virtual const char *name() const = 0;
  virtual const char *kind() const = 0;    // shared by modes of one family, for messages
  virtual std::vector<std::string> keywords() const { return {}; }    // its own keywords
  // a keyword of this mode at arg[iarg]: the words it took (>= 2), 0 if not
  // its own (then iarg + 1 < narg is guaranteed)
  virtual int keyword(int /*narg*/, char ** /*arg*/, int /*iarg*/) { return 0; }
  virtual void check() {}        // after parse: its settings against the common ones
  virtual void setup() {}        // after the styles are found
  virtual std::string header() const = 0;    // "mode ..., at most ..." for the first line
  virtual void load_step(RelaxPeriUnsat::Step &) = 0;
  virtual void finish() {}       // after the last load step

  // the registry
  static std::unique_ptr<RelaxMode> create(const std::string &name, class LAMMPS *lmp,
                                           RelaxPeriUnsat &run);
  static std::vector<std::string> names();

 protected:
  RelaxPeriUnsat &run;
};

}    // namespace LAMMPS_NS

#endif
