/* ----------------------------------------------------------------------
   peri-unsat: fixed-width per-atom arrays of the internal fixes (header)
------------------------------------------------------------------------- */

#include "fix_peri_unsat_peratom.h"

#include "atom.h"
#include "error.h"
#include "memory.h"

using namespace LAMMPS_NS;

FixPeriUnsatPerAtom::FixPeriUnsatPerAtom(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg)
{
}

FixPeriUnsatPerAtom::~FixPeriUnsatPerAtom()
{
  if (started) {
    atom->delete_callback(id, Atom::GROW);
    if (restart_peratom) atom->delete_callback(id, Atom::RESTART);
  }
  for (auto &s : slots) {
    if (s.vec) memory->destroy(*s.vec);
    else memory->destroy(*s.arr);
  }
}

void FixPeriUnsatPerAtom::add_vector(double **vec, const char *name)
{
  *vec = nullptr;
  slots.push_back({vec, nullptr, 1, name});
  width += 1;
}

void FixPeriUnsatPerAtom::add_array(double ***arr, int ncols, const char *name)
{
  *arr = nullptr;
  slots.push_back({nullptr, arr, ncols, name});
  width += ncols;
}

void FixPeriUnsatPerAtom::start()
{
  create_attribute = 1;
  grow_arrays(atom->nmax);
  atom->add_callback(Atom::GROW);
  if (restart_peratom) atom->add_callback(Atom::RESTART);
  started = 1;
  for (int i = 0; i < atom->nlocal; i++) set_arrays(i);
}

void FixPeriUnsatPerAtom::grow_arrays(int n)
{
  for (auto &s : slots) {
    if (s.vec) memory->grow(*s.vec, n, s.name);
    else memory->grow(*s.arr, n, s.ncols, s.name);
  }
  nmax_store = n;
  arrays_grown();
}

void FixPeriUnsatPerAtom::copy_arrays(int i, int j, int)
{
  for (const auto &s : slots)
    for (int c = 0; c < s.ncols; c++) at(s, j, c) = at(s, i, c);
}

void FixPeriUnsatPerAtom::set_arrays(int i)
{
  for (const auto &s : slots)
    for (int c = 0; c < s.ncols; c++) at(s, i, c) = 0.0;
  init_atom(i);
}

int FixPeriUnsatPerAtom::pack_exchange(int i, double *buf)
{
  int m = 0;
  for (const auto &s : slots)
    for (int c = 0; c < s.ncols; c++) buf[m++] = at(s, i, c);
  return m;
}

int FixPeriUnsatPerAtom::unpack_exchange(int nlocal, double *buf)
{
  int m = 0;
  for (const auto &s : slots)
    for (int c = 0; c < s.ncols; c++) at(s, nlocal, c) = buf[m++];
  return m;
}

int FixPeriUnsatPerAtom::pack_restart(int i, double *buf)
{
  buf[0] = 1 + width;
  return pack_exchange(i, &buf[1]) + 1;
}

void FixPeriUnsatPerAtom::unpack_restart(int nlocal, int nth)
{
  double **extra = atom->extra;
  int m = 0;
  for (int i = 0; i < nth; i++) m += static_cast<int>(extra[nlocal][m]);
  if (static_cast<int>(extra[nlocal][m]) != 1 + width)
    error->one(FLERR, "fix {} {}: the restart file holds {} values per atom, this plugin {}",
               id, style, static_cast<int>(extra[nlocal][m]) - 1, width);
  unpack_exchange(nlocal, &extra[nlocal][m + 1]);
}

double FixPeriUnsatPerAtom::memory_usage()
{
  return (double) nmax_store * width * sizeof(double);
}
