/* ----------------------------------------------------------------------
   peri-unsat: compute peri/unsat/atom (see the header for the columns)
   Values are those of the last force evaluation.
------------------------------------------------------------------------- */

#include "compute_peri_unsat_atom.h"

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "fix_peri_unsat_bonds.h"
#include "fix_peri_unsat_suction.h"
#include "force.h"
#include "memory.h"
#include "pair_peri_unsat.h"
#include "update.h"

using namespace LAMMPS_NS;

static constexpr int NCOL = 13;

ComputePeriUnsatAtom::ComputePeriUnsatAtom(LAMMPS *lmp, int narg, char **arg) :
    Compute(lmp, narg, arg), nmax(0), values(nullptr), nkb(0), kb(nullptr), pair(nullptr)
{
  if (narg != 3)
    error->all(FLERR, "compute peri/unsat/atom takes no arguments after the style, got {}",
               narg - 3);
  peratom_flag = 1;
  size_peratom_cols = NCOL;
}

ComputePeriUnsatAtom::~ComputePeriUnsatAtom()
{
  memory->destroy(values);
  memory->destroy(kb);
}

void ComputePeriUnsatAtom::init()
{
  pair = PairPeriUnsat::require(lmp, "compute peri/unsat/atom");
}

void ComputePeriUnsatAtom::compute_peratom()
{
  invoked_peratom = update->ntimestep;
  if (atom->nmax > nmax) {
    memory->destroy(values);
    nmax = atom->nmax;
    memory->create(values, nmax, NCOL, "peri/unsat/atom:values");
    array_atom = values;
  }
  const int nlocal = atom->nlocal;
  const int *mask = atom->mask;
  const int *type = atom->type;
  auto *fb = pair->fix_bonds;
  const bool have = fb && fb->built && pair->theta;
  for (int i = 0; i < nlocal; i++) {
    for (int c = 0; c < NCOL; c++) values[i][c] = 0.0;
    if (!(mask[i] & groupbit) || !fb) continue;
    const double s = pair->fix_suction->suction[i];
    const double sr = pair->saturation(type[i], s);
    values[i][0] = s;
    values[i][1] = sr;
    values[i][2] = pair->suction_stress(type[i], s);
    if (have) {
      values[i][3] = pair->theta[i];
      values[i][4] = pair->damage[i];
    }
    values[i][5] = fb->wvolume[i];
  }
  // column 7: the stiffness row bound of the current positions (collective)
  if (have) {
    comm->forward_comm();
    pair->compute_state();
    if (nmax > nkb) {
      memory->destroy(kb);
      nkb = nmax;
      memory->create(kb, 7 * nkb, "peri/unsat/atom:kb");
    }
    // columns 8-13: the block-diagonal bound D_i (xx yy zz xy xz yz)
    pair->stiffness_bound(kb, kb + nkb);
    for (int i = 0; i < nlocal; i++)
      if (mask[i] & groupbit) {
        values[i][6] = kb[i];
        for (int c = 0; c < 6; c++) values[i][7 + c] = kb[nkb + 6 * i + c];
      }
  }
}

double ComputePeriUnsatAtom::memory_usage()
{
  return (double) nmax * NCOL * sizeof(double) + 7.0 * nkb * sizeof(double);
}
