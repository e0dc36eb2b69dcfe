/* ----------------------------------------------------------------------
   peri-unsat: internal fix PERI_UNSAT_BONDS (see the header)

   Families are built once, in setup_pre_force of the first run or minimize,
   i.e. after neighbor lists exist and before the first force evaluation.
   A bond is in the family of i when |X_j - X_i| < delta_ij (reference
   positions x0).  The weighted volume m_i is computed then and kept fixed.
------------------------------------------------------------------------- */

#include "fix_peri_unsat_bonds.h"

#include "atom.h"
#include "pair.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "pair_peri_unsat.h"
#include "peri_unsat_math.h"
#include "peri_unsat_restart.h"

#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;
using namespace PeriUnsat;

// per-atom scalars carried in exchange/restart buffers before the bonds
static constexpr int NSCALAR = 3;    // npartner, wvolume, vref
static constexpr int NPERBOND = 5;   // partner tag, r0, work, emech, tbond
static constexpr double VOLUME_RATIO_MIN = 1.0e-3;   // smallest V_i / mean V_j of its family

/* ---------------------------------------------------------------------- */

FixPeriUnsatBonds::FixPeriUnsatBonds(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), npartner(nullptr), partner(nullptr), r0(nullptr), work(nullptr),
    emech(nullptr), tbond(nullptr),
    wvolume(nullptr), vref(nullptr), list(nullptr), pair(nullptr)
{
  auto *owner = PairPeriUnsat::find(lmp);
  if (narg != 3 || !owner || !owner->creating_fix || strcmp(id, "PERI_UNSAT_BONDS") != 0)
    error->all(FLERR,
               "fix {} {}: style PERI_UNSAT_BONDS is internal to pair_style peri/unsat, which "
               "creates it; do not define it in an input",
               id, style);

  restart_global = 1;
  restart_peratom = 1;
  create_attribute = 1;

  maxpartner = 1;
  built = 0;
  restored = 0;
  natoms_built = 0;
  bond_version = 0;
  breaks_from = -1;
  nmax = 0;

  grow_arrays(atom->nmax);
  atom->add_callback(Atom::GROW);
  atom->add_callback(Atom::RESTART);

  for (int i = 0; i < atom->nlocal; i++) set_arrays(i);
}

/* ---------------------------------------------------------------------- */

FixPeriUnsatBonds::~FixPeriUnsatBonds()
{
  atom->delete_callback(id, Atom::GROW);
  atom->delete_callback(id, Atom::RESTART);
  memory->destroy(npartner);
  memory->destroy(partner);
  memory->destroy(r0);
  memory->destroy(work);
  memory->destroy(emech);
  memory->destroy(tbond);
  memory->destroy(wvolume);
  memory->destroy(vref);
}

/* ---------------------------------------------------------------------- */

int FixPeriUnsatBonds::setmask()
{
  return PRE_FORCE | MIN_PRE_FORCE;
}

/* ---------------------------------------------------------------------- */

void FixPeriUnsatBonds::init()
{
  pair = PairPeriUnsat::require(lmp, "fix PERI_UNSAT_BONDS");
  if (built) pair->families_built = 1;
  if (!built) neighbor->add_request(this, NeighConst::REQ_FULL | NeighConst::REQ_OCCASIONAL);
}

void FixPeriUnsatBonds::init_list(int, NeighList *ptr)
{
  list = ptr;
}

/* ---------------------------------------------------------------------- */

void FixPeriUnsatBonds::setup_pre_force(int)
{
  if (!built) build_families();

  // deleted or lost atoms leave bonds to nothing: refuse rather than guess
  if (atom->natoms != natoms_built)
    error->all(FLERR,
               "pair_style peri/unsat: the system has {} atoms but its bond families were built "
               "with {}; atoms must not be deleted (delete_atoms, lost atoms) or added after "
               "the first run. Build a new system (or 'pair_style none' and define peri/unsat "
               "anew) to change the point set",
               atom->natoms, natoms_built);

  // atoms created after the families were built have no bonds
  tagint orphan = first_atom_where([&](int i) { return wvolume[i] <= 0.0; });
  if (orphan > 0)
    error->all(FLERR,
               "pair_style peri/unsat: atom {} has no bond family (it was created after the "
               "families were built in the first run)",
               orphan);
}

/* ----------------------------------------------------------------------
   lowest tag of a local atom satisfying pred on any rank, 0 if none
------------------------------------------------------------------------- */

tagint FixPeriUnsatBonds::first_atom_where(const std::function<bool(int)> &pred)
{
  tagint mine = MAXTAGINT, all;
  for (int i = 0; i < atom->nlocal; i++)
    if (pred(i)) mine = MIN(mine, atom->tag[i]);
  MPI_Allreduce(&mine, &all, 1, MPI_LMP_TAGINT, MPI_MIN, world);
  return (all == MAXTAGINT) ? 0 : all;
}

/* ---------------------------------------------------------------------- */

void FixPeriUnsatBonds::build_families()
{
  neighbor->build_one(list);

  const int nlocal = atom->nlocal;
  double **x0 = atom->x0;

  // the list holds the pairs within horizon + skin at the current positions:
  // it has every pair within a horizon of the reference positions only while
  // no point is more than skin / 2 from its reference position
  double umax = 0.0;
  for (int i = 0; i < nlocal; i++) {
    double d[3] = {atom->x[i][0] - x0[i][0], atom->x[i][1] - x0[i][1], atom->x[i][2] - x0[i][2]};
    if (domain->xperiodic || domain->yperiodic || domain->zperiodic)
      domain->minimum_image(FLERR, d);
    umax = MAX(umax, std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]));
  }
  double umax_all;
  MPI_Allreduce(&umax, &umax_all, 1, MPI_DOUBLE, MPI_MAX, world);
  // (a warning: a pair whose current distance still lies within the list's
  // reach is found, so a moved point loses bonds only where it moved away)
  if (umax_all > 0.5 * neighbor->skin && comm->me == 0)
    error->warning(FLERR,
                   "pair_style peri/unsat: when the bond families are built (the first run) a "
                   "point is {:.6g} from its reference position x0, more than half the neighbour "
                   "skin {:.6g}; the families come from a neighbour list of the current "
                   "positions, so a bond whose ends moved apart beyond horizon + skin is missed. "
                   "Build them before moving points (run 0), or enlarge the skin (neighbor SKIN "
                   "bin)",
                   umax_all, neighbor->skin);
  const double *vfrac = atom->vfrac;
  const int *type = atom->type;
  const tagint *tag = atom->tag;
  double **cut = pair->cut;
  const int periodic = domain->xperiodic || domain->yperiodic || domain->zperiodic;

  const int inum = list->inum;
  const int *ilist = list->ilist;
  const int *numneigh = list->numneigh;
  int **firstneigh = list->firstneigh;

  // a periodic box narrower than two horizons would give a partner two images
  // inside the horizon (and a point its own image): refuse it
  if (periodic) {
    double dmax = 0.0;
    for (int a = 1; a <= atom->ntypes; a++)
      for (int b = 1; b <= atom->ntypes; b++) dmax = MAX(dmax, cut[a][b]);
    const char *axis[3] = {"x", "y", "z"};
    const int per[3] = {domain->xperiodic, domain->yperiodic, domain->zperiodic};
    for (int k = 0; k < 3; k++)
      if (per[k] && domain->prd[k] < 2.0 * dmax)
        error->all(FLERR,
                   "pair_style peri/unsat: the periodic box length {:.6g} in {} is below twice "
                   "the largest horizon {:.6g}; a bond family needs each partner once, so the "
                   "periodic length must be at least 2 x horizon",
                   domain->prd[k], axis[k], dmax);
  }

  // the neighbour list reaches horizon + skin and, in a periodic box, holds
  // ghost images of one partner (and of the atom itself); with x0 measured by
  // the minimum image they all look alike, so a partner is taken once by tag
  auto taken = [&](int i, int n, tagint t) {
    if (!periodic) return false;
    if (t == tag[i]) return true;
    for (int k = 0; k < n; k++)
      if (partner[i][k] == t) return true;
    return false;
  };

  auto inside = [&](int i, int j, double &rr) {
    double d[3] = {x0[j][0] - x0[i][0], x0[j][1] - x0[i][1], x0[j][2] - x0[i][2]};
    if (periodic) domain->minimum_image(FLERR, d);
    const double rsq = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    const double delta = cut[type[i]][type[j]];
    rr = std::sqrt(rsq);
    return delta > 0.0 && rsq < delta * delta;
  };

  // count partners, size the arrays once for the whole system

  int mylocal = 0;      // an upper bound (images counted too): the arrays' width
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    int n = 0;
    double rr;
    for (int jj = 0; jj < numneigh[i]; jj++)
      if (inside(i, firstneigh[i][jj] & NEIGHMASK, rr)) n++;
    mylocal = MAX(mylocal, n);
  }
  int maxall;
  MPI_Allreduce(&mylocal, &maxall, 1, MPI_INT, MPI_MAX, world);
  grow_partner_width(MAX(maxall, 1));

  for (int i = 0; i < nlocal; i++) {
    npartner[i] = 0;
    wvolume[i] = 0.0;
    vref[i] = 0.0;
  }

  tagint same[2] = {MAXTAGINT, MAXTAGINT};    // the lowest pair at one reference position
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    for (int jj = 0; jj < numneigh[i]; jj++) {
      const int j = firstneigh[i][jj] & NEIGHMASK;
      double rr;
      if (taken(i, npartner[i], tag[j]) || !inside(i, j, rr)) continue;
      if (rr <= 0.0) {
        const tagint a = MIN(tag[i], tag[j]), b = MAX(tag[i], tag[j]);
        if (a < same[0] || (a == same[0] && b < same[1])) same[0] = a, same[1] = b;
        continue;
      }
      const int k = npartner[i]++;
      partner[i][k] = tag[j];
      r0[i][k] = rr;
      work[i][k] = 0.0;
      emech[i][k] = 0.0;
      tbond[i][k] = 0.0;
      const double delta = cut[type[i]][type[j]];
      const double wv = influence(pair->influence_kind, rr, delta) *
          partial_volume(rr, delta, pair->lc_partial) * vfrac[j];
      wvolume[i] += wv * rr * rr;
      vref[i] += vfrac[j];
    }
  }

  // every rank learns the lowest offending tags, so the error is a clean error->all
  // whose text is printed whichever rank found it
  tagint sameall[2];
  MPI_Allreduce(&same[0], &sameall[0], 1, MPI_LMP_TAGINT, MPI_MIN, world);
  if (same[0] != sameall[0]) same[1] = MAXTAGINT;
  MPI_Allreduce(&same[1], &sameall[1], 1, MPI_LMP_TAGINT, MPI_MIN, world);
  if (sameall[0] != MAXTAGINT)
    error->all(FLERR,
               "pair_style peri/unsat: atoms {} and {} share the same reference position; "
               "every point needs a place of its own",
               sameall[0], sameall[1]);

  tagint lonely = first_atom_where([&](int i) { return npartner[i] == 0; });
  if (lonely > 0)
    error->all(FLERR,
               "pair_style peri/unsat: atom {} has no neighbour inside its horizon; the "
               "horizon (pair_coeff delta) must exceed the local point spacing",
               lonely);

  // a point far smaller than its neighbours feels forces ~ its volume: the
  // minimizer's tolerance on force then no longer moves it with them
  // (measured: at 1e-5 of the mean its displacement is 1 % off, at 1e-6 it
  // does not move at all; at 1e-3 it is within 3e-4)
  tagint tiny = first_atom_where([&](int i) {
    return !(vfrac[i] >= VOLUME_RATIO_MIN * vref[i] / npartner[i]);
  });
  if (tiny > 0) {
    double info[2] = {0.0, 0.0}, all[2];
    const int i = atom->map(tiny);
    if (i >= 0 && i < nlocal) {
      info[0] = vfrac[i];
      info[1] = vref[i] / npartner[i];
    }
    MPI_Allreduce(info, all, 2, MPI_DOUBLE, MPI_SUM, world);
    error->all(FLERR,
               "pair_style peri/unsat: atom {} has volume {:.4g}, below {:g} of the mean volume "
               "{:.4g} of its neighbours; such a point does not follow its neighbours in a "
               "minimization. Give it a volume of its own size, or merge it with a neighbour",
               tiny, all[0], VOLUME_RATIO_MIN, all[1]);
  }

  built = 1;
  natoms_built = atom->natoms;
  pair->families_built = 1;
  bond_version++;
  breaks_from = -1;

  bigint nb = 0, nball;
  int most = 0, mostall;
  for (int i = 0; i < nlocal; i++) {
    nb += npartner[i];
    most = MAX(most, npartner[i]);
  }
  MPI_Allreduce(&nb, &nball, 1, MPI_LMP_BIGINT, MPI_SUM, world);
  MPI_Allreduce(&most, &mostall, 1, MPI_INT, MPI_MAX, world);
  if (comm->me == 0)
    utils::logmesg(lmp,
                   "peri/unsat: built bond families: {} bonds, {:.2f} per atom, at most {}\n",
                   nball / 2, atom->natoms > 0 ? (double) nball / atom->natoms : 0.0, mostall);
}

/* ----------------------------------------------------------------------
   widen the per-bond arrays to w columns, keeping their contents
------------------------------------------------------------------------- */

void FixPeriUnsatBonds::grow_partner_width(int w)
{
  if (w <= maxpartner && partner) return;
  const int old = partner ? maxpartner : 0;
  tagint **np;
  memory->create(np, MAX(nmax, 1), w, "peri/unsat:partner");
  for (int i = 0; i < nmax; i++)
    for (int k = 0; k < old; k++) np[i][k] = partner[i][k];
  memory->destroy(partner);
  partner = np;
  for (double ***arr : {&r0, &work, &emech, &tbond}) {
    double **na;
    memory->create(na, MAX(nmax, 1), w, "peri/unsat:bond_data");
    for (int i = 0; i < nmax; i++)
      for (int k = 0; k < old; k++) na[i][k] = (*arr)[i][k];
    memory->destroy(*arr);
    *arr = na;
  }
  maxpartner = w;
}

/* ---------------------------------------------------------------------- */

void FixPeriUnsatBonds::grow_arrays(int n)
{
  memory->grow(npartner, n, "peri/unsat:npartner");
  memory->grow(wvolume, n, "peri/unsat:wvolume");
  memory->grow(vref, n, "peri/unsat:vref");
  memory->grow(partner, n, maxpartner, "peri/unsat:partner");
  memory->grow(r0, n, maxpartner, "peri/unsat:r0");
  memory->grow(work, n, maxpartner, "peri/unsat:work");
  memory->grow(emech, n, maxpartner, "peri/unsat:emech");
  memory->grow(tbond, n, maxpartner, "peri/unsat:tbond");
  nmax = n;
}

void FixPeriUnsatBonds::copy_arrays(int i, int j, int)
{
  breaks_from = -1;    // local indices change: the break log no longer applies
  npartner[j] = npartner[i];
  wvolume[j] = wvolume[i];
  vref[j] = vref[i];
  for (int k = 0; k < npartner[i]; k++) {
    partner[j][k] = partner[i][k];
    r0[j][k] = r0[i][k];
    work[j][k] = work[i][k];
    emech[j][k] = emech[i][k];
    tbond[j][k] = tbond[i][k];
  }
}

void FixPeriUnsatBonds::set_arrays(int i)
{
  npartner[i] = 0;
  wvolume[i] = 0.0;
  vref[i] = 0.0;
}

/* ---------------------------------------------------------------------- */

int FixPeriUnsatBonds::pack_exchange(int i, double *buf)
{
  int m = 0;
  buf[m++] = npartner[i];
  buf[m++] = wvolume[i];
  buf[m++] = vref[i];
  for (int k = 0; k < npartner[i]; k++) {
    buf[m++] = ubuf(partner[i][k]).d;
    buf[m++] = r0[i][k];
    buf[m++] = work[i][k];
    buf[m++] = emech[i][k];
    buf[m++] = tbond[i][k];
  }
  return m;
}

int FixPeriUnsatBonds::unpack_exchange(int nlocal, double *buf)
{
  int m = 0;
  npartner[nlocal] = static_cast<int>(buf[m++]);
  wvolume[nlocal] = buf[m++];
  vref[nlocal] = buf[m++];
  for (int k = 0; k < npartner[nlocal]; k++) {
    partner[nlocal][k] = (tagint) ubuf(buf[m++]).i;
    r0[nlocal][k] = buf[m++];
    work[nlocal][k] = buf[m++];
    emech[nlocal][k] = buf[m++];
    tbond[nlocal][k] = buf[m++];
  }
  return m;
}

/* ---------------------------------------------------------------------- */

void FixPeriUnsatBonds::write_restart(FILE *fp)
{
  write_restart_doubles(comm->me, fp,
                        {(double) built, (double) maxpartner, (double) bond_version,
                         (double) natoms_built});
}

void FixPeriUnsatBonds::restart(char *buf)
{
  auto *list = (double *) buf;
  built = static_cast<int>(list[0]);
  grow_partner_width(static_cast<int>(list[1]));
  bond_version = static_cast<bigint>(list[2]) + 1;
  breaks_from = -1;
  natoms_built = static_cast<bigint>(list[3]);
  restored = 1;
}

int FixPeriUnsatBonds::pack_restart(int i, double *buf)
{
  const int m = pack_exchange(i, &buf[1]) + 1;
  buf[0] = m;
  return m;
}

void FixPeriUnsatBonds::unpack_restart(int nlocal, int nth)
{
  double **extra = atom->extra;
  int m = 0;
  for (int i = 0; i < nth; i++) m += static_cast<int>(extra[nlocal][m]);
  m++;
  const int n = static_cast<int>(extra[nlocal][m]);
  if (n > maxpartner) grow_partner_width(n);
  unpack_exchange(nlocal, &extra[nlocal][m]);
}

int FixPeriUnsatBonds::size_restart(int i)
{
  return 1 + NSCALAR + NPERBOND * npartner[i];
}

int FixPeriUnsatBonds::maxsize_restart()
{
  return 1 + NSCALAR + NPERBOND * maxpartner;
}

/* ---------------------------------------------------------------------- */

double FixPeriUnsatBonds::memory_usage()
{
  return (double) nmax * (sizeof(int) + 3 * sizeof(double)) +
      (double) nmax * maxpartner * (sizeof(tagint) + 4 * sizeof(double));
}

/* ----------------------------------------------------------------------
   the operations on the bond state
------------------------------------------------------------------------- */

int FixPeriUnsatBonds::break_bond(int i, int k)
{
  const tagint p = partner[i][k];
  if (p <= 0) return 0;
  partner[i][k] = -p;
  bond_version++;
  if (breaks_from >= 0) breaks.push_back({i, k});
  return 1;
}

const std::vector<std::array<int, 2>> *FixPeriUnsatBonds::break_log() const
{
  // every change of bond_version since the log began must be a logged break
  if (breaks_from < 0 || bond_version - breaks_from != (bigint) breaks.size()) return nullptr;
  return &breaks;
}

void FixPeriUnsatBonds::clear_break_log()
{
  breaks.clear();
  breaks_from = bond_version;
}

int FixPeriUnsatBonds::partner_index(int i, int k, const char *who) const
{
  const tagint jtag = std::abs(partner[i][k]);
  const int j = atom->map(jtag);
  if (j < 0)
    error->one(FLERR,
               "{}: bond partner {} of atom {} is neither a local nor a ghost atom on this "
               "rank; enlarge the ghost region with comm_modify cutoff (now {} + skin)",
               who, jtag, atom->tag[i], force->pair ? force->pair->cutforce : 0.0);
  // without periodic images an atom has one copy on a rank (owned or ghost),
  // which the map gives; closest_image would walk its (one-entry) chain
  if (!(domain->xperiodic || domain->yperiodic || domain->zperiodic)) return j;
  return domain->closest_image(i, j);
}
