/* ----------------------------------------------------------------------
   peri-unsat: compute peri/unsat/bond/local (see the header for the columns)
------------------------------------------------------------------------- */

#include "compute_peri_unsat_bond_local.h"

#include "atom.h"
#include "domain.h"
#include "error.h"
#include "fix_peri_unsat_bonds.h"
#include "force.h"
#include "memory.h"
#include "pair_peri_unsat.h"
#include "update.h"

#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;

static constexpr int NCOL = 7;

ComputePeriUnsatBondLocal::ComputePeriUnsatBondLocal(LAMMPS *lmp, int narg, char **arg) :
    Compute(lmp, narg, arg), nmax(0), values(nullptr), pair(nullptr)
{
  only_broken = 0;
  if (narg == 4 && strcmp(arg[3], "broken") == 0) only_broken = 1;
  else if (narg != 3)
    error->all(FLERR, "compute peri/unsat/bond/local: expected no argument or 'broken' after the "
               "style, got '{}'", arg[3]);
  local_flag = 1;
  size_local_rows = 0;
  size_local_cols = NCOL;
}

ComputePeriUnsatBondLocal::~ComputePeriUnsatBondLocal()
{
  memory->destroy(values);
}

void ComputePeriUnsatBondLocal::init()
{
  pair = PairPeriUnsat::require(lmp, "compute peri/unsat/bond/local");
}

/* ----------------------------------------------------------------------
   count the rows (fill = 0) or fill them (fill = 1)
------------------------------------------------------------------------- */

int ComputePeriUnsatBondLocal::count(int fill)
{
  auto *fb = pair->fix_bonds;
  if (!fb || !fb->built) return 0;
  const int nlocal = atom->nlocal;
  const int *mask = atom->mask;
  const tagint *tag = atom->tag;
  double **x = atom->x;
  int n = 0;
  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    for (int k = 0; k < fb->npartner[i]; k++) {
      const tagint p = fb->partner[i][k];
      const tagint jtag = (p < 0) ? -p : p;
      if (jtag <= tag[i]) continue;    // the bond is reported by its lower-tag atom
      if (only_broken && p > 0) continue;
      const int j = fb->partner_index(i, k, "compute peri/unsat/bond/local");
      if (!(mask[j] & groupbit)) continue;
      if (fill) {
        const double rr = fb->r0[i][k];
        const double dx = x[j][0] - x[i][0], dy = x[j][1] - x[i][1], dz = x[j][2] - x[i][2];
        double *v = values[n];
        v[0] = (double) tag[i];
        v[1] = (double) jtag;
        v[2] = (p > 0) ? 1.0 : 0.0;
        v[3] = (rr > 0.0) ? fb->emech[i][k] / rr : 0.0;
        v[4] = fb->work[i][k];
        v[5] = rr;
        v[6] = std::sqrt(dx * dx + dy * dy + dz * dz);
      }
      n++;
    }
  }
  return n;
}

void ComputePeriUnsatBondLocal::compute_local()
{
  invoked_local = update->ntimestep;
  const int n = count(0);
  if (n > nmax) {
    memory->destroy(values);
    nmax = n;
    memory->create(values, nmax, NCOL, "peri/unsat/bond/local:values");
  }
  size_local_rows = n;
  array_local = values;
  count(1);
}

double ComputePeriUnsatBondLocal::memory_usage()
{
  return (double) nmax * NCOL * sizeof(double);
}
