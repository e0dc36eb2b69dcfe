/* ----------------------------------------------------------------------
   peri-unsat: internal fix PERI_UNSAT_SUCTION (see the header)
------------------------------------------------------------------------- */

#include "fix_peri_unsat_suction.h"

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "pair_peri_unsat.h"

#include <cstring>

using namespace LAMMPS_NS;

static constexpr double RESTART_VERSION = 1.0;

FixPeriUnsatSuction::FixPeriUnsatSuction(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), suction(nullptr), restored(0), nmax(0)
{
  auto *owner = dynamic_cast<PairPeriUnsat *>(force->pair_match("peri/unsat", 1));
  if (narg != 3 || !owner || !owner->creating_fix || strcmp(id, PairPeriUnsat::FIX_SUCTION_ID) != 0)
    error->all(FLERR,
               "fix {} {}: style {} is internal to pair_style peri/unsat, which creates it; do "
               "not define it in an input",
               id, style, PairPeriUnsat::FIX_SUCTION_ID);
  restart_global = 1;
  restart_peratom = 1;
  create_attribute = 1;
  peratom_flag = 1;    // f_PERI_UNSAT_SUCTION = per-atom suction, dumpable
  size_peratom_cols = 0;
  peratom_freq = 1;

  grow_arrays(atom->nmax);
  atom->add_callback(Atom::GROW);
  atom->add_callback(Atom::RESTART);
  for (int i = 0; i < atom->nlocal; i++) set_arrays(i);
}

FixPeriUnsatSuction::~FixPeriUnsatSuction()
{
  atom->delete_callback(id, Atom::GROW);
  atom->delete_callback(id, Atom::RESTART);
  memory->destroy(suction);
}

void FixPeriUnsatSuction::grow_arrays(int n)
{
  memory->grow(suction, n, "peri/unsat:suction");
  nmax = n;
  vector_atom = suction;
}

void FixPeriUnsatSuction::copy_arrays(int i, int j, int)
{
  suction[j] = suction[i];
}

void FixPeriUnsatSuction::set_arrays(int i)
{
  suction[i] = 0.0;
}

int FixPeriUnsatSuction::pack_exchange(int i, double *buf)
{
  buf[0] = suction[i];
  return 1;
}

int FixPeriUnsatSuction::unpack_exchange(int nlocal, double *buf)
{
  suction[nlocal] = buf[0];
  return 1;
}

void FixPeriUnsatSuction::write_restart(FILE *fp)
{
  if (comm->me != 0) return;
  double list[1] = {RESTART_VERSION};
  int size = sizeof(double);
  fwrite(&size, sizeof(int), 1, fp);
  fwrite(list, sizeof(double), 1, fp);
}

void FixPeriUnsatSuction::restart(char *buf)
{
  const double version = ((double *) buf)[0];
  if (version != RESTART_VERSION)
    error->all(FLERR, "fix {}: the restart file holds suction data of format {}, this plugin "
               "reads format {}; write the restart again with this version", id, version,
               RESTART_VERSION);
  restored = 1;
}

int FixPeriUnsatSuction::pack_restart(int i, double *buf)
{
  buf[0] = 2;
  buf[1] = suction[i];
  return 2;
}

void FixPeriUnsatSuction::unpack_restart(int nlocal, int nth)
{
  double **extra = atom->extra;
  int m = 0;
  for (int i = 0; i < nth; i++) m += static_cast<int>(extra[nlocal][m]);
  suction[nlocal] = extra[nlocal][m + 1];
}

double FixPeriUnsatSuction::memory_usage()
{
  return (double) nmax * sizeof(double);
}
