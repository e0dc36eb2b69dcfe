/* ----------------------------------------------------------------------
   peri-unsat: internal fix PERI_UNSAT_DYNAMICS (see the header)
------------------------------------------------------------------------- */

#include "fix_peri_unsat_dynamics.h"
#include "fix_peri_unsat_friction.h"

#include "atom.h"
#include "comm.h"
#include "compute.h"
#include "error.h"
#include "force.h"
#include "kspace.h"
#include "memory.h"
#include "modify.h"
#include "neighbor.h"
#include "output.h"
#include "pair_peri_unsat.h"
#include "peri_unsat_math.h"
#include "timer.h"
#include "update.h"

#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

int FixPeriUnsatDynamics::creating = 0;
const char *const FixPeriUnsatDynamics::MASS_NAMES[NMASS] = {"adr", "block", "physical"};

/* ---------------------------------------------------------------------- */

FixPeriUnsatDynamics::FixPeriUnsatDynamics(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), mass(nullptr), kbound(nullptr), mblock(nullptr), minv(nullptr),
    bound_out(nullptr), nmax(0), pair(nullptr)
{
  if (!creating || narg != 3 || strcmp(id, "PERI_UNSAT_DYNAMICS") != 0)
    error->all(FLERR,
               "fix {} {}: style PERI_UNSAT_DYNAMICS is internal to peri/unsat/relax (mode "
               "dynamic), which creates it; do not define it in an input",
               id, style);
  time_integrate = 1;
  peratom_flag = 1;
  size_peratom_cols = 7;
  peratom_freq = 1;
  kind = ADR;
  safety = 0.9;
  damp = 1.0;
  dt = 1.0;
  omega = 0.0;
  c = 0.0;
  skip = 1;
  renew = 0;
  a_prev = b_prev = 0.0;
}

FixPeriUnsatDynamics::~FixPeriUnsatDynamics()
{
  memory->destroy(mass);
  memory->destroy(kbound);
  memory->destroy(mblock);
  memory->destroy(minv);
  memory->destroy(bound_out);
}

int FixPeriUnsatDynamics::setmask()
{
  return INITIAL_INTEGRATE | FINAL_INTEGRATE | END_OF_STEP | POST_RUN;
}

void FixPeriUnsatDynamics::configure(int mass_kind, double s, double d)
{
  kind = mass_kind;
  safety = s;
  damp = d;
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
  ended = 0;
  renew = 0;
  update_mass();
  start_motion();
}

/* ----------------------------------------------------------------------
   the check of watch(): at the end of every n-th step of a run and of its
   last step.  A nonzero return ends the run after this step: 1 (done) by a
   forced timeout that post_run() takes back, 2 (the check found LAMMPS'
   timeout expired, which it has forced) as LAMMPS' own.  LAMMPS tallies the
   energy and virial at a run's last step and prints its thermo output
   there (which thermo keywords read after the run need); a run that ends
   earlier gets both at the step it ends
------------------------------------------------------------------------- */

void FixPeriUnsatDynamics::watch(int n, std::function<int()> check)
{
  check_every = n;
  checker = std::move(check);
}

void FixPeriUnsatDynamics::unwatch()
{
  check_every = 0;
  checker = nullptr;
}

void FixPeriUnsatDynamics::end_of_step()
{
  if (!checker) return;
  const bigint n = update->ntimestep;
  if ((n - update->firststep) % check_every != 0 && n != update->laststep) return;
  const int r = checker();
  if (!r) return;
  ended = r;
  if (n == update->laststep) return;
  tally_energy();
  output->next_thermo = n;
  output->write(n);
  if (r == 1) {
    timer->force_timeout();
    forced = 1;
  }
}

void FixPeriUnsatDynamics::post_run()
{
  if (forced) timer->reset_timeout();
  forced = 0;
  pair->cancel_bound();
}

/* ----------------------------------------------------------------------
   energy and virial of the current state, global and, where a compute asks
   for them, per atom, as Verlet's step would tally them (its flags, the
   pair and kspace terms); the forces this evaluation gives are those of the
   step's own evaluation and are not kept
------------------------------------------------------------------------- */

void FixPeriUnsatDynamics::tally_energy()
{
  const bigint n = update->ntimestep;
  int eflag = ENERGY_GLOBAL, vflag = VIRIAL_PAIR;
  for (const auto *c : modify->get_compute_list()) {
    if (c->peatomflag) eflag |= ENERGY_ATOM;
    if (c->pressatomflag) vflag |= VIRIAL_ATOM;
  }
  update->eflag_global = update->vflag_global = n;
  if (eflag & ENERGY_ATOM) update->eflag_atom = n;
  if (vflag & VIRIAL_ATOM) update->vflag_atom = n;
  const size_t nf = 3 * (size_t) (atom->nlocal + atom->nghost);
  std::vector<double> fkeep(nf);
  if (nf) memcpy(fkeep.data(), &atom->f[0][0], nf * sizeof(double));
  if (nf) memset(&atom->f[0][0], 0, nf * sizeof(double));
  if (force->pair && force->pair->compute_flag) force->pair->compute(eflag, vflag);
  if (force->kspace && force->kspace->compute_flag) force->kspace->compute(eflag, vflag);
  if (nf) memcpy(&atom->f[0][0], fkeep.data(), nf * sizeof(double));
}

void FixPeriUnsatDynamics::start_motion()
{
  velocity_update(0.0, 0.5 * dt);    // v^{1/2} = dt F^0 / (2M)
  c = 0.0;
  omega = 0.0;
  skip = 0;
}

/* ----------------------------------------------------------------------
   the group's local atoms that move and those that are held (frozen types)
------------------------------------------------------------------------- */

void FixPeriUnsatDynamics::sort_atoms()
{
  const int *mask = atom->mask, *type = atom->type;
  moving.clear();
  held.clear();
  for (int i = 0; i < atom->nlocal; i++)
    if (mask[i] & groupbit) (pair->frozen[type[i]] ? held : moving).push_back(i);
}

// a frozen point must carry no force (its bonds to other frozen points are
// not computed): the first local one that does, or -1
int FixPeriUnsatDynamics::unheld() const
{
  double **f = atom->f;
  for (const int i : held)
    if (f[i][0] != 0.0 || f[i][1] != 0.0 || f[i][2] != 0.0) return i;
  return -1;
}

// the error for the point of lowest ID that unheld() found on any rank. Collective.
void FixPeriUnsatDynamics::refuse_unheld(int i)
{
  const tagint mine = (i >= 0) ? atom->tag[i] : MAXTAGINT;
  tagint first;
  MPI_Allreduce(&mine, &first, 1, MPI_LMP_TAGINT, MPI_MIN, world);
  double info[4] = {0.0, 0.0, 0.0, 0.0}, all[4];
  if (i >= 0 && mine == first) {
    info[0] = atom->type[i];
    for (int c = 0; c < 3; c++) info[1 + c] = atom->f[i][c];
  }
  MPI_Allreduce(info, all, 4, MPI_DOUBLE, MPI_SUM, world);
  error->all(FLERR, "fix {}: atom {} of frozen type {} (pair_style peri/unsat frozen) has the force "
             "({:g}, {:g}, {:g}); frozen points must be held (fix setforce 0.0 0.0 0.0 on their "
             "group)", id, first, (int) all[0], all[1], all[2], all[3]);
}

/* ----------------------------------------------------------------------
   v = c1 v + c2 F / M, then du . F and du . M du of the step du = dt v
------------------------------------------------------------------------- */

void FixPeriUnsatDynamics::velocity_update(double c1, double c2)
{
  double **v = atom->v, **f = atom->f;
  double ab[2] = {0.0, 0.0}, all[2];
  for (const int i : moving) {
    if (kind == BLOCK) {
      double a[3], du[3];
      PeriUnsat::sym6_times(minv + 6 * i, f[i], a);
      for (int k = 0; k < 3; k++) {
        v[i][k] = c1 * v[i][k] + c2 * a[k];
        du[k] = dt * v[i][k];
        ab[0] += du[k] * f[i][k];
      }
      const double *m = mblock + 6 * i;
      ab[1] += m[0] * du[0] * du[0] + m[1] * du[1] * du[1] + m[2] * du[2] * du[2] +
          2.0 * (m[3] * du[0] * du[1] + m[4] * du[0] * du[2] + m[5] * du[1] * du[2]);
      continue;
    }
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

void FixPeriUnsatDynamics::update_mass()
{
  const int nlocal = atom->nlocal;
  if (atom->nmax > nmax) {
    nmax = atom->nmax;
    memory->destroy(mass);
    memory->destroy(kbound);
    memory->create(mass, nmax, "PERI_UNSAT_DYNAMICS:mass");
    memory->create(kbound, nmax, "PERI_UNSAT_DYNAMICS:kbound");
    memory->destroy(mblock);
    memory->destroy(minv);
    if (kind == BLOCK) {
      memory->create(mblock, 6 * nmax, "PERI_UNSAT_DYNAMICS:mblock");
      memory->create(minv, 6 * nmax, "PERI_UNSAT_DYNAMICS:minv");
    }
    memory->destroy(bound_out);
    memory->create(bound_out, nmax, 7, "PERI_UNSAT_DYNAMICS:bound_out");
    array_atom = bound_out;
  }
  sort_atoms();
  pair->stiffness_bound(kbound, (kind == BLOCK) ? mblock : nullptr, true);
  if (kind == BLOCK)    // the base's springs, isotropic: what they add to k_i
    for (int i = 0; i < nlocal; i++) mass[i] = kbound[i];
  for (auto *f : modify->get_fix_by_style("^peri/unsat/friction$"))
    dynamic_cast<FixPeriUnsatFriction *>(f)->add_stiffness(kbound);
  if (kind == BLOCK)
    for (int i = 0; i < nlocal; i++)
      for (int c = 0; c < 3; c++) mblock[6 * i + c] += kbound[i] - mass[i];
  for (int i = 0; i < nlocal; i++) {
    bound_out[i][0] = kbound[i];
    for (int c = 0; c < 6; c++) bound_out[i][1 + c] = (kind == BLOCK) ? mblock[6 * i + c] : 0.0;
  }
  const double *rho = atom->rmass, *vfrac = atom->vfrac;
  if (kind == PHYSICAL) {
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
    if (kind == BLOCK) block_masses(kmean);
  }
}

// points left without an intact bond are held in place: stop them
void FixPeriUnsatDynamics::stop_isolated()
{
  const double *vint = pair->intact_volume();
  double **v = atom->v;
  for (int i = 0; i < atom->nlocal; i++)
    if (vint && vint[i] <= 0.0) v[i][0] = v[i][1] = v[i][2] = 0.0;
}

void FixPeriUnsatDynamics::masses_after_breaks()
{
  stop_isolated();
  renew = 1;
  skip = 1;
  pair->request_bound(kind == BLOCK);    // taken along by the next force evaluation
}

/* ----------------------------------------------------------------------
   M_i = D_i / (4 safety^2) from the block bound in mblock, and M_i^-1.  A
   direction the bonds of a point do not stiffen gets a floor of 1e-3 of the
   trace (a heavier mass is as stable).  The bound holds at the state it was
   computed for; a point whose bonds lie in a plane has almost no stiffness
   across it there, but gains k (u / r)^2 as it moves across it by u, so a
   mass without the floor could let it fly off before the next update (a
   version with 1e-9 blew up on the 50 mm disc); with it, u may reach about
   3 % of r.  It also keeps the inverse by cofactors accurate (a
   block of rank one has a determinant of round-off).  An atom without
   stiffness gets the mean scalar mass (it carries no force).
------------------------------------------------------------------------- */

void FixPeriUnsatDynamics::block_masses(double kmean)
{
  const double scale = 1.0 / (4.0 * safety * safety);
  for (int i = 0; i < atom->nlocal; i++) {
    double *m = mblock + 6 * i, *w = minv + 6 * i;
    if (!(kbound[i] > 0.0) || !(m[0] + m[1] + m[2] > 0.0)) {
      m[0] = m[1] = m[2] = kmean;
      m[3] = m[4] = m[5] = 0.0;
    }
    const double floor = 1.0e-3 * (m[0] + m[1] + m[2]);
    for (int c = 0; c < 6; c++) m[c] *= scale;
    for (int c = 0; c < 3; c++) m[c] += floor * scale;
    const double det = PeriUnsat::sym6_inverse(m, w);
    if (!(det > 0.0))
      error->one(FLERR, "fix {}: the block mass of atom {} is not positive definite (determinant "
                 "{}); mode dynamic mass block needs a stiffness bound of full rank",
                 id, atom->tag[i], det);
  }
}

/* ---------------------------------------------------------------------- */

void FixPeriUnsatDynamics::initial_integrate(int)
{
  double **x = atom->x, **v = atom->v;
  for (const int i : moving) {
    x[i][0] += dt * v[i][0];
    x[i][1] += dt * v[i][1];
    x[i][2] += dt * v[i][2];
  }
}

void FixPeriUnsatDynamics::final_integrate()
{
  // bonds broke at the last check, or atoms were re-sorted or migrated: the
  // masses of this state (after a migration alone, the same values)
  if (renew || neighbor->ago == 0) update_mass();
  renew = 0;

  double **v = atom->v, **f = atom->f;

  // q[1]: contact pairs that engaged since the masses were made and that
  // their bound did not count: the masses are made anew at this state;
  // q[2]: frozen points with a force
  const int bad = unheld();
  double q[3] = {0.0, (double) pair->contacts_outside_bound(), (bad >= 0) ? 1.0 : 0.0}, qall[3];
  for (const int i : moving)
    q[0] += dt * (v[i][0] * f[i][0] + v[i][1] * f[i][1] + v[i][2] * f[i][2]);
  MPI_Allreduce(q, qall, 3, MPI_DOUBLE, MPI_SUM, world);
  if (qall[2] > 0.0) refuse_unheld(bad);
  if (qall[1] > 0.0) {
    update_mass();
    nrenew++;
    skip = 1;    // a change of the masses is no stiffness
  }
  if (!skip && b_prev > 0.0) {
    const double w2 = -(qall[0] - a_prev) / b_prev;
    if (w2 > 0.0) {
      omega = std::sqrt(w2);
      c = MIN(damp * 2.0 * omega, 2.0 / dt);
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
  double m = 0.0, all;
  for (const int i : moving) {
    if (kind == BLOCK) {
      double p[3];
      PeriUnsat::sym6_times(mblock + 6 * i, v[i], p);
      m = MAX(m, std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]));
    } else {
      const double v2 = v[i][0] * v[i][0] + v[i][1] * v[i][1] + v[i][2] * v[i][2];
      m = MAX(m, mass[i] * std::sqrt(v2));
    }
  }
  MPI_Allreduce(&m, &all, 1, MPI_DOUBLE, MPI_MAX, world);
  // a motion not yet measured counts at the highest frequency the bound allows
  const double w = (omega > 0.0) ? omega : 2.0 / dt;
  return all * w;
}

double FixPeriUnsatDynamics::memory_usage()
{
  return ((kind == BLOCK) ? 21.0 : 9.0) * nmax * sizeof(double);
}
