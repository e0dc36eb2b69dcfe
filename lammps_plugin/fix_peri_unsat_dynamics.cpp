/* ----------------------------------------------------------------------
   peri-unsat: internal fix PERI_UNSAT_DYNAMICS (see the header)
------------------------------------------------------------------------- */

#include "fix_peri_unsat_dynamics.h"
#include "fix_peri_unsat_friction.h"

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "neighbor.h"
#include "pair_peri_unsat.h"

#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

int FixPeriUnsatDynamics::creating = 0;

/* ---------------------------------------------------------------------- */

FixPeriUnsatDynamics::FixPeriUnsatDynamics(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), mass(nullptr), kbound(nullptr), nmax(0), pair(nullptr)
{
  if (!creating || narg != 3 || strcmp(id, "PERI_UNSAT_DYNAMICS") != 0)
    error->all(FLERR,
               "fix {} {}: style PERI_UNSAT_DYNAMICS is internal to peri/unsat/relax (mode "
               "dynamic), which creates it; do not define it in an input",
               id, style);
  time_integrate = 1;
  physical = 0;
  safety = 0.9;
  dt = 1.0;
  omega = 0.0;
  c = 0.0;
  skip = 1;
  a_prev = b_prev = 0.0;
}

FixPeriUnsatDynamics::~FixPeriUnsatDynamics()
{
  memory->destroy(mass);
  memory->destroy(kbound);
}

int FixPeriUnsatDynamics::setmask()
{
  return INITIAL_INTEGRATE | FINAL_INTEGRATE;
}

void FixPeriUnsatDynamics::configure(int phys, double s)
{
  physical = phys;
  safety = s;
}

/* ---------------------------------------------------------------------- */

void FixPeriUnsatDynamics::init()
{
  pair = PairPeriUnsat::require(lmp, "mode dynamic of peri/unsat/relax");
}

/* ----------------------------------------------------------------------
   forces F^0 of the start state are known: masses, then v^{1/2} = dt F^0/(2M)
------------------------------------------------------------------------- */

void FixPeriUnsatDynamics::setup(int)
{
  update_mass();
  start_motion();
}

void FixPeriUnsatDynamics::start_motion()
{
  velocity_update(0.0, 0.5 * dt);    // v^{1/2} = dt F^0 / (2M)
  c = 0.0;
  omega = 0.0;
  skip = 0;
}

/* ----------------------------------------------------------------------
   v = c1 v + c2 F / M, then du . F and du . M du of the step du = dt v
------------------------------------------------------------------------- */

void FixPeriUnsatDynamics::velocity_update(double c1, double c2)
{
  double **v = atom->v, **f = atom->f;
  const int *mask = atom->mask;
  double ab[2] = {0.0, 0.0}, all[2];
  for (int i = 0; i < atom->nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    const double im = c2 / mass[i];
    for (int k = 0; k < 3; k++) {
      v[i][k] = c1 * v[i][k] + im * f[i][k];
      const double du = dt * v[i][k];
      ab[0] += du * f[i][k];
      ab[1] += mass[i] * du * du;
    }
  }
  MPI_Allreduce(ab, all, 2, MPI_DOUBLE, MPI_SUM, world);
  a_prev = all[0];
  b_prev = all[1];
}

/* ---------------------------------------------------------------------- */

void FixPeriUnsatDynamics::update_mass(int changed)
{
  const int nlocal = atom->nlocal;
  if (atom->nmax > nmax) {
    nmax = atom->nmax;
    memory->destroy(mass);
    memory->destroy(kbound);
    memory->create(mass, nmax, "PERI_UNSAT_DYNAMICS:mass");
    memory->create(kbound, nmax, "PERI_UNSAT_DYNAMICS:kbound");
  }
  pair->stiffness_bound(kbound);
  for (auto *f : modify->get_fix_by_style("^peri/unsat/friction$"))
    dynamic_cast<FixPeriUnsatFriction *>(f)->add_stiffness(kbound);
  if (changed) {
    // points left without an intact bond are held in place: stop them
    const double *vint = pair->intact_volume();
    double **v = atom->v;
    for (int i = 0; i < nlocal; i++)
      if (vint && vint[i] <= 0.0) v[i][0] = v[i][1] = v[i][2] = 0.0;
  }
  const double *rho = atom->rmass, *vfrac = atom->vfrac;
  if (physical) {
    // dt = safety x 2 min sqrt(rho V / k)
    double q = INFINITY, qall;
    for (int i = 0; i < nlocal; i++) {
      mass[i] = rho[i] * vfrac[i];
      if (!(mass[i] > 0.0))
        error->one(FLERR, "fix {}: atom {} has mass density {} x volume {}; mode dynamic mass "
                   "physical needs positive masses", id, atom->tag[i], rho[i], vfrac[i]);
      if (kbound[i] > 0.0) q = MIN(q, mass[i] / kbound[i]);
    }
    MPI_Allreduce(&q, &qall, 1, MPI_DOUBLE, MPI_MIN, world);
    if (!std::isfinite(qall))
      error->all(FLERR, "fix {}: no atom has a stiffness (no bonds, no contact)", id);
    dt = safety * 2.0 * std::sqrt(qall);
  } else {
    // dt = 1 and M_i = k_i / (4 safety^2); an atom without stiffness carries
    // no force (isolated and held), any positive mass will do
    double ksum[2] = {0.0, 0.0}, kall[2];
    for (int i = 0; i < nlocal; i++)
      if (kbound[i] > 0.0) {
        ksum[0] += kbound[i];
        ksum[1] += 1.0;
      }
    MPI_Allreduce(ksum, kall, 2, MPI_DOUBLE, MPI_SUM, world);
    if (!(kall[1] > 0.0))
      error->all(FLERR, "fix {}: no atom has a stiffness (no bonds, no contact)", id);
    const double kmean = kall[0] / kall[1];
    dt = 1.0;
    for (int i = 0; i < nlocal; i++)
      mass[i] = ((kbound[i] > 0.0) ? kbound[i] : kmean) / (4.0 * safety * safety);
  }
  if (changed) skip = 1;
}

/* ---------------------------------------------------------------------- */

void FixPeriUnsatDynamics::initial_integrate(int)
{
  double **x = atom->x, **v = atom->v;
  const int *mask = atom->mask;
  for (int i = 0; i < atom->nlocal; i++)
    if (mask[i] & groupbit) {
      x[i][0] += dt * v[i][0];
      x[i][1] += dt * v[i][1];
      x[i][2] += dt * v[i][2];
    }
}

void FixPeriUnsatDynamics::final_integrate()
{
  // atoms were re-sorted or migrated: their masses are rebuilt (same values)
  if (neighbor->ago == 0) update_mass();

  double **v = atom->v, **f = atom->f;
  const int *mask = atom->mask;
  const int nlocal = atom->nlocal;

  double q = 0.0, qall;
  for (int i = 0; i < nlocal; i++)
    if (mask[i] & groupbit)
      q += dt * (v[i][0] * f[i][0] + v[i][1] * f[i][1] + v[i][2] * f[i][2]);
  MPI_Allreduce(&q, &qall, 1, MPI_DOUBLE, MPI_SUM, world);
  if (!skip && b_prev > 0.0) {
    const double w2 = -(qall - a_prev) / b_prev;
    if (w2 > 0.0) {
      omega = std::sqrt(w2);
      c = MIN(2.0 * omega, 2.0 / dt);
    } else {
      c = 0.0;
    }
  }
  skip = 0;

  velocity_update((2.0 - c * dt) / (2.0 + c * dt), 2.0 * dt / (2.0 + c * dt));
}

/* ---------------------------------------------------------------------- */

double FixPeriUnsatDynamics::motion_force()
{
  double **v = atom->v;
  const int *mask = atom->mask;
  double m = 0.0, all;
  for (int i = 0; i < atom->nlocal; i++)
    if (mask[i] & groupbit) {
      const double v2 = v[i][0] * v[i][0] + v[i][1] * v[i][1] + v[i][2] * v[i][2];
      m = MAX(m, mass[i] * std::sqrt(v2));
    }
  MPI_Allreduce(&m, &all, 1, MPI_DOUBLE, MPI_MAX, world);
  // a motion not yet measured counts at the highest frequency the bound allows
  const double w = (omega > 0.0) ? omega : 2.0 / dt;
  return all * w;
}

double FixPeriUnsatDynamics::memory_usage()
{
  return 2.0 * nmax * sizeof(double);
}
