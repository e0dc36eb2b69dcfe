/* ----------------------------------------------------------------------
   peri-unsat: internal fix PERI_UNSAT_RELAX_STATE (see the header)
------------------------------------------------------------------------- */

#include "fix_peri_unsat_relax_state.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix_peri_unsat_bonds.h"
#include "memory.h"
#include "peri_unsat_restart.h"

#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;

/* ---------------------------------------------------------------------- */

FixPeriUnsatRelaxState::FixPeriUnsatRelaxState(LAMMPS *lmp, int narg, char **arg) :
    FixPeriUnsatPerAtom(lmp, narg, arg), xlast(nullptr), dlast(nullptr)
{
  if (narg != 3 || strcmp(id, "PERI_UNSAT_RELAX_STATE") != 0)
    error->all(FLERR,
               "fix {} {}: style PERI_UNSAT_RELAX_STATE is internal to peri/unsat/relax, which "
               "creates it; do not define it in an input",
               id, style);
  restart_global = 1;
  restart_peratom = 1;
  nstates = 0;
  load_last = load_prev = 0.0;
  add_array(&xlast, 3, "peri/unsat/relax:xlast");
  add_array(&dlast, 3, "peri/unsat/relax:dlast");
  start();
}

void FixPeriUnsatRelaxState::init_atom(int i)
{
  for (int k = 0; k < 3; k++) xlast[i][k] = atom->x[i][k];
}

/* ---------------------------------------------------------------------- */

void FixPeriUnsatRelaxState::accept(double load)
{
  double **x = atom->x;
  const int nlocal = atom->nlocal;
  const int periodic = domain->xperiodic || domain->yperiodic || domain->zperiodic;
  for (int i = 0; i < nlocal; i++) {
    double d[3] = {x[i][0] - xlast[i][0], x[i][1] - xlast[i][1], x[i][2] - xlast[i][2]};
    if (periodic) domain->minimum_image(FLERR, d);
    for (int k = 0; k < 3; k++) {
      dlast[i][k] = (nstates > 0) ? d[k] : 0.0;
      xlast[i][k] = x[i][k];
    }
  }
  load_prev = load_last;
  load_last = load;
  nstates++;
}

int FixPeriUnsatRelaxState::extrapolate(double load, const FixPeriUnsatBonds *bonds)
{
  if (nstates < 2) return 0;
  const double dl = load_last - load_prev;
  if (!(std::fabs(dl) > 1.0e-12 * std::fabs(load_last))) return 0;
  const double c = (load - load_last) / dl;
  if (!std::isfinite(c) || c == 0.0) return 0;
  double **x = atom->x;
  for (int i = 0; i < atom->nlocal; i++) {
    const double ci = (bonds && !bonds->has_intact_bond(i)) ? 0.0 : c;    // a loose point stays
    for (int k = 0; k < 3; k++) x[i][k] = xlast[i][k] + ci * dlast[i][k];
  }
  return 1;
}


/* ---------------------------------------------------------------------- */

void FixPeriUnsatRelaxState::write_restart(FILE *fp)
{
  write_restart_doubles(comm->me, fp, {(double) nstates, load_last, load_prev});
}

void FixPeriUnsatRelaxState::restart(char *buf)
{
  auto *list = (double *) buf;
  nstates = static_cast<int>(list[0]);
  load_last = list[1];
  load_prev = list[2];
}

