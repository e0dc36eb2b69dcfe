/* ----------------------------------------------------------------------
   peri-unsat: fix peri/unsat/fracture

   fix ID group peri/unsat/fracture [sequential b] [select global|local] [seed S]
       pair I J [energy G0] [stretch s_c] [shear gamma_c] [scatter weibull m | normal cov [per bond|point]] [pair ...]

   The bond force density of bond ij is T = t_ij + t_ji = omega (r0 (A_i + A_j)
   + e (B_i + B_j)) (see pair_peri_unsat.cpp).  Its mechanical extension is
     e_m = e + r0 (P_i + P_j)/2,  P_i = S_r(s_i) s_i / (3 K_i),
   the extension measured from the stress-free shrunk length: a freely
   shrinking body has e_m = 0 and T = 0, a fully restrained one e_m > 0.
   The bond work is w = integral T de_m, accumulated by the trapezoid rule
   between accepted states.  A bond in tension (e_m > 0) breaks when
   w >= w_c = 4 G0 / (pi delta^4) or e_m / r0 > s_c; with shear gamma_c the
   stretch ratio is combined with the tangential strain t / gamma_c (the
   relative displacement across the bond with the rotation of the mean
   nonlocal deformation gradient and the free shrinkage removed) as
   sqrt(ratio_s^2 + ratio_t^2), the tangential part in tension and
   compression (doc/fix_peri_unsat_fracture.md).  Every quantity is
   symmetric in i and j, so both ranks holding a bond decide alike.

   Global vector: [1] broken bonds in total, [2] broken at the last pass,
   [3] points without intact bonds, [4] max criterion ratio of intact bonds.
------------------------------------------------------------------------- */

#include "fix_peri_unsat_fracture.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix_peri_unsat_bonds.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "pair_peri_unsat.h"
#include "peri_unsat_keywords.h"
#include "peri_unsat_math.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

static constexpr double MY_PI = 3.14159265358979323846;

// elliptic envelope of the normal and tangential ratios of a bond (the
// stretch criterion alone when there is no tangential part)
static inline double mixed_ratio(double rs, double rt)
{
  return (rt > 0.0) ? std::sqrt(rs * rs + rt * rt) : rs;
}

// the per-pair criteria: keyword, and what a message calls its value (positive,
// or 'off'); the values go to g0, scrit, gcrit in this order
namespace {
struct Criterion {
  const char *key, *what;
};
constexpr Criterion CRITERIA[] = {{"energy", "fracture energy G0"},
                                  {"stretch", "critical stretch s_c"},
                                  {"shear", "critical tangential strain gamma_c"}};
constexpr int NCRITERIA = sizeof(CRITERIA) / sizeof(CRITERIA[0]);
}    // namespace

/* ---------------------------------------------------------------------- */

FixPeriUnsatFracture::FixPeriUnsatFracture(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), g0(nullptr), scrit(nullptr), gcrit(nullptr), wcrit(nullptr),
    scatter(nullptr),
    spar(nullptr), spoint(nullptr), slaw(nullptr), st0(nullptr), ratio(nullptr),
    nratio_rows(0), nratio_cols(0), rbelow_last(0.0), sfactor(nullptr), sfpartner(nullptr), sfowner(nullptr),
    plan_builds(-1), plan_made(0), plan_nlocal(-1), plan_nghost(-1), mbond(nullptr), mnear(nullptr),
    commvec(nullptr),
    defgrad(nullptr), ndefgrad(0), comm_what(COMM_SCALAR), any_shear(0), loose_tol(0.0),
    looseflag(nullptr), nloose(0), nmaxatom(0), pair(nullptr), fix_bonds(nullptr), screen_on(1),
    ref_valid(0), ref_plan(-1), nscreened(0), nscreen_eval(0), nscreen_planned(0)
{
  if (!PairPeriUnsat::find(lmp))
    error->all(FLERR,
               "fix peri/unsat/fracture requires pair_style peri/unsat (defined before the fix); "
               "the current pair style is {}",
               force->pair_style ? force->pair_style : "none");
  if (narg < 6) utils::missing_cmd_args(FLERR, "fix peri/unsat/fracture", error);

  const int n = atom->ntypes + 1;
  memory->create(g0, n, n, "peri/unsat/fracture:g0");
  memory->create(scrit, n, n, "peri/unsat/fracture:scrit");
  memory->create(gcrit, n, n, "peri/unsat/fracture:gcrit");
  memory->create(wcrit, n, n, "peri/unsat/fracture:wcrit");
  memory->create(scatter, n, n, "peri/unsat/fracture:scatter");
  memory->create(spar, n, n, "peri/unsat/fracture:spar");
  memory->create(spoint, n, n, "peri/unsat/fracture:spoint");
  memory->create(slaw, n, n, "peri/unsat/fracture:slaw");
  memory->create(st0, n, n, "peri/unsat/fracture:st0");
  for (int i = 0; i < n; i++)
    for (int j = 0; j < n; j++) {
      g0[i][j] = scrit[i][j] = gcrit[i][j] = wcrit[i][j] = spar[i][j] = 0.0;
      scatter[i][j] = SCATTER_NONE;
      spoint[i][j] = 0;
      slaw[i][j] = STRENGTH_STRETCH;
      st0[i][j] = 0.0;
    }
  seed = 1;

  band = 0.01;
  local = 0;
  comm_forward = NDEFGRAD;
  comm_reverse = 1;    // the screen's needf
  // the keywords with one value, read by one table (peri_unsat_keywords.h)
  using K = PeriUnsatKeywords::Keyword;
  const std::vector<K> ONE_VALUE = {
      {"seed", K::BIGINT, &seed, PeriUnsatKeywords::not_negative, "seed {} must be >= 0", {}},
      {"loose", K::REAL, &loose_tol, [](double v) { return v > 0.0 && v < 1.0; },
       "loose {} must be in (0, 1) (the share of the largest eigenvalue of a point's bond "
       "shape tensor below which a direction counts as lost)", {}},
      {"select", K::WORD, &local, nullptr, "select '{}' must be global or local",
       {"global", "local"}},
      {"screen", K::WORD, &screen_on, nullptr, "screen '{}' must be yes or no", {"no", "yes"}},
      {"sequential", K::REAL, &band, [](double v) { return v > 0.0 && v <= 1.0; },
       "sequential band {} must be in (0, 1] (1 = break every bond past its criterion at once)",
       {}}};
  int iarg = 3;
  while (iarg < narg) {
    if (const int used = PeriUnsatKeywords::parse_keyword(lmp, "fix peri/unsat/fracture",
                                                          ONE_VALUE, narg, arg, iarg)) {
      iarg += used;
      continue;
    }
    if (strcmp(arg[iarg], "pair") != 0)
      error->all(FLERR, "fix peri/unsat/fracture: expected 'pair I J ...', got '{}'", arg[iarg]);
    if (iarg + 3 > narg) utils::missing_cmd_args(FLERR, "fix peri/unsat/fracture pair", error);
    int ilo, ihi, jlo, jhi;
    utils::bounds(FLERR, arg[iarg + 1], 1, atom->ntypes, ilo, ihi, error);
    utils::bounds(FLERR, arg[iarg + 2], 1, atom->ntypes, jlo, jhi, error);
    const char *pi = arg[iarg + 1], *pj = arg[iarg + 2];    // the pair, for messages
    iarg += 3;
    double value[NCRITERIA] = {0.0, 0.0, 0.0};    // the criteria in CRITERIA's order
    int nkey = 0;
    int skind = SCATTER_NONE, sperpoint = 0, tlaw = STRENGTH_STRETCH;
    double sp = 0.0, t0 = 0.0;
    while (iarg < narg && strcmp(arg[iarg], "pair") != 0 &&
           !PeriUnsatKeywords::find(ONE_VALUE, arg[iarg])) {
      if (strcmp(arg[iarg], "scatter") == 0) {
        if (iarg + 3 > narg) utils::missing_cmd_args(FLERR, "fix peri/unsat/fracture scatter", error);
        sp = utils::numeric(FLERR, arg[iarg + 2], false, lmp);
        if (strcmp(arg[iarg + 1], "weibull") == 0) {
          skind = SCATTER_WEIBULL;
          if (!(sp >= 1.0) || !std::isfinite(sp))
            error->all(FLERR, "fix peri/unsat/fracture: Weibull modulus {} must be >= 1 (a "
                       "larger modulus, less scatter)", arg[iarg + 2]);
        } else if (strcmp(arg[iarg + 1], "normal") == 0) {
          skind = SCATTER_NORMAL;
          if (!(sp > 0.0 && sp <= 0.3))
            error->all(FLERR, "fix peri/unsat/fracture: coefficient of variation {} must be in "
                       "(0, 0.3] (the normal factor is truncated at 3 standard deviations and "
                       "must stay positive)", arg[iarg + 2]);
        } else {
          error->all(FLERR, "fix peri/unsat/fracture: scatter '{}' must be weibull or normal",
                     arg[iarg + 1]);
        }
        iarg += 3;
        if (iarg < narg && strcmp(arg[iarg], "per") == 0) {
          if (iarg + 2 > narg) utils::missing_cmd_args(FLERR, "fix peri/unsat/fracture scatter per", error);
          if (strcmp(arg[iarg + 1], "bond") == 0) sperpoint = 0;
          else if (strcmp(arg[iarg + 1], "point") == 0) sperpoint = 1;
          else
            error->all(FLERR, "fix peri/unsat/fracture: scatter per '{}' must be bond or point",
                       arg[iarg + 1]);
          iarg += 2;
        }
        continue;
      }
      if (strcmp(arg[iarg], "strength") == 0) {
        if (iarg + 2 > narg)
          utils::missing_cmd_args(FLERR, "fix peri/unsat/fracture strength", error);
        if (strcmp(arg[iarg + 1], "stretch") == 0) {
          tlaw = STRENGTH_STRETCH;
          iarg += 2;
        } else if (strcmp(arg[iarg + 1], "bishop") == 0) {
          if (iarg + 3 > narg)
            error->all(FLERR, "fix peri/unsat/fracture: 'strength bishop' takes sigma_t0, the "
                       "tensile strength at saturation");
          tlaw = STRENGTH_BISHOP;
          t0 = utils::numeric(FLERR, arg[iarg + 2], false, lmp);
          if (!(t0 > 0.0) || !std::isfinite(t0))
            error->all(FLERR, "fix peri/unsat/fracture: strength bishop sigma_t0 = {} must be "
                       "positive (the tensile strength at saturation, a pressure)",
                       arg[iarg + 2]);
          iarg += 3;
        } else {
          error->all(FLERR, "fix peri/unsat/fracture: strength '{}' must be stretch or bishop",
                     arg[iarg + 1]);
        }
        continue;
      }
      if (iarg + 2 > narg) utils::missing_cmd_args(FLERR, "fix peri/unsat/fracture", error);
      int c = 0;
      while (c < NCRITERIA && strcmp(arg[iarg], CRITERIA[c].key) != 0) c++;
      if (c == NCRITERIA)
        error->all(FLERR,
                   "fix peri/unsat/fracture: unknown keyword '{}' after pair {} {}; expected "
                   "energy, stretch, shear, scatter or strength",
                   arg[iarg], pi, pj);
      const bool off = strcmp(arg[iarg + 1], "off") == 0;
      value[c] = off ? 0.0 : utils::numeric(FLERR, arg[iarg + 1], false, lmp);
      if (!off && !(value[c] > 0.0))
        error->all(FLERR, "fix peri/unsat/fracture: {} = {} must be positive (or 'off')",
                   CRITERIA[c].what, arg[iarg + 1]);
      nkey++;
      iarg += 2;
    }
    if (nkey == 0)
      error->all(FLERR,
                 "fix peri/unsat/fracture: pair {} {} needs 'energy G0', 'stretch s_c' and/or "
                 "'shear gamma_c' (use 'energy off stretch off' for unbreakable bonds)",
                 pi, pj);
    for (int i = ilo; i <= ihi; i++)
      for (int j = jlo; j <= jhi; j++) {
        double **const table[NCRITERIA] = {g0, scrit, gcrit};
        for (int c = 0; c < NCRITERIA; c++) table[c][i][j] = table[c][j][i] = value[c];
        scatter[i][j] = scatter[j][i] = skind;
        spar[i][j] = spar[j][i] = sp;
        spoint[i][j] = spoint[j][i] = sperpoint;
        slaw[i][j] = slaw[j][i] = tlaw;
        st0[i][j] = st0[j][i] = t0;
      }
  }

  for (int i = 1; i < n; i++)
    for (int j = 1; j < n; j++)
      if (gcrit[i][j] > 0.0) any_shear = 1;

  vector_flag = 1;
  size_vector = 4;
  global_freq = 1;
  extvector = 0;

  nbroken_total = nbroken_last = nisolated = 0;
  max_ratio = 0.0;
}

FixPeriUnsatFracture::~FixPeriUnsatFracture()
{
  memory->destroy(g0);
  memory->destroy(scrit);
  memory->destroy(gcrit);
  memory->destroy(defgrad);
  memory->destroy(looseflag);
  memory->destroy(wcrit);
  destroy_slots();
  memory->destroy(mbond);
  memory->destroy(mnear);
  memory->destroy(scatter);
  memory->destroy(spar);
  memory->destroy(spoint);
  memory->destroy(slaw);
  memory->destroy(st0);
}

int FixPeriUnsatFracture::setmask()
{
  return POST_FORCE | MIN_POST_FORCE;
}

/* ---------------------------------------------------------------------- */

void FixPeriUnsatFracture::init()
{
  pair = PairPeriUnsat::require(lmp, "fix peri/unsat/fracture");
  fix_bonds = pair->fix_bonds;
  if (!fix_bonds) error->all(FLERR, "fix peri/unsat/fracture: pair_style peri/unsat is not set up");

  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = 1; j <= atom->ntypes; j++) {
      const double delta = pair->cut[i][j];
      wcrit[i][j] = (g0[i][j] > 0.0 && delta > 0.0)
          ? 4.0 * g0[i][j] / (MY_PI * delta * delta * delta * delta)
          : 0.0;
    }
  // the types with some breakable pair, and with some pair under the
  // tangential criterion: the scan and the deformation gradients skip the
  // points of the others (a held container's bonds among themselves)
  breakable_type.assign(atom->ntypes + 1, 0);
  shear_type.assign(atom->ntypes + 1, 0);
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = 1; j <= atom->ntypes; j++) {
      if (wcrit[i][j] > 0.0 || scrit[i][j] > 0.0 || gcrit[i][j] > 0.0) breakable_type[i] = 1;
      if (gcrit[i][j] > 0.0) shear_type[i] = 1;
    }
  if (fix_bonds->built) nbroken_total = count_broken();
  plan_builds = -1;    // the criteria may have changed

  // isolated points are held by zeroing their force after every force call;
  // a fix that adds forces later would undo that
  bool after = false;
  for (auto *f : modify->get_fix_list()) {
    if (f == this) {
      after = true;
      continue;
    }
    if (after && (f->setmask() & (POST_FORCE | MIN_POST_FORCE)) && strcmp(f->style, "setforce") != 0 &&
        comm->me == 0)
      error->warning(FLERR,
                     "fix {} peri/unsat/fracture: fix {} ({}) is defined after it and acts after "
                     "it on forces; points without bonds are held only if fix {} comes last",
                     id, f->id, f->style, id);
  }
}

/* ----------------------------------------------------------------------
   broken bonds in the system, each counted once (at the lower tag)
------------------------------------------------------------------------- */

bigint FixPeriUnsatFracture::count_broken()
{
  const tagint *tag = atom->tag;
  bigint n = 0, all;
  for (int i = 0; i < atom->nlocal; i++)
    for (int k = 0; k < fix_bonds->npartner[i]; k++) {
      const tagint p = fix_bonds->partner[i][k];
      if (p < 0 && tag[i] < -p) n++;
    }
  MPI_Allreduce(&n, &all, 1, MPI_LMP_BIGINT, MPI_SUM, world);
  return all;
}

/* ----------------------------------------------------------------------
   points without intact bonds have no stiffness: hold them where they are
   (zero force, hence a zero search direction in every minimize)
------------------------------------------------------------------------- */

void FixPeriUnsatFracture::hold_isolated()
{
  const double *vint = pair->intact_volume();
  if (!vint) return;
  double **f = atom->f;
  const int *mask = atom->mask;
  for (int i = 0; i < atom->nlocal; i++)
    if ((mask[i] & groupbit) && vint[i] <= 0.0) f[i][0] = f[i][1] = f[i][2] = 0.0;
}

void FixPeriUnsatFracture::setup(int vflag)
{
  post_force(vflag);
}

void FixPeriUnsatFracture::min_setup(int vflag)
{
  post_force(vflag);
}

void FixPeriUnsatFracture::post_force(int)
{
  hold_isolated();
}

void FixPeriUnsatFracture::min_post_force(int)
{
  hold_isolated();
}

/* ---------------------------------------------------------------------- */

/* ----------------------------------------------------------------------
   criterion ratio of every bond at the current state (in ratio[][]); with
   commit, the state is accepted: its bond work, mechanical extension and
   force are stored.  With screen (and commit), only the bonds the screen
   does not decide are evaluated, if the reference holds; otherwise every
   bond, and with commit the state becomes the screen's reference.  Returns
   the largest ratio of the bonds evaluated (global).  Collective.
------------------------------------------------------------------------- */

double FixPeriUnsatFracture::scan(int commit, int screen, int current)
{
  if (!pair || !fix_bonds || !fix_bonds->built)
    error->all(FLERR, "fix {} peri/unsat/fracture: bonds are evaluated before any run", id);

  // ghost positions of the accepted state, then its force-state coefficients
  if (!current) {
    comm->forward_comm();
    pair->compute_state();
  }

  const double *A = pair->coef_A();
  const double *B = pair->coef_B();
  const double *P = pair->coef_P();
  const double *Fs = pair->coef_F();
  const double *Ss = pair->coef_S();
  const int nlocal = atom->nlocal;
  int *npartner = fix_bonds->npartner;
  update_plan();
  grow_slots();
  const int screened = screen && commit && screen_select();
  const int record = commit && !screened && screen_on;
  if (any_shear) {
    if (screened) {
      // the screen computed F of every point: the rotations where needed
      for (int i = 0; i < nlocal; i++)
        if (needf[i] > 0.0 && shear_type[atom->type[i]] && gsh[i] < INFINITY) point_polar(i);
      comm_what = COMM_DEFGRAD;
      comm->forward_comm(this, NDEFGRAD);
      comm_what = COMM_SCALAR;
    } else {
      deformation_gradients(record);
    }
  }

  // pass 1: work of every breakable bond at this state and its criterion
  // ratio max(w/w_c, s/s_c) (0 for bonds in compression or unbreakable).
  // Every term is symmetric in i and j to the last bit (sums of the ends'
  // coefficients, squared differences, the same stored work at both slots),
  // so a bond between two local points is evaluated once for both of its
  // slots (the plan lists it once)
  unresolved.clear();
  double rmax = 0.0, rbelow = 0.0;
  hits.clear();
  if (local)    // select local compares with the ratios of every bond (neighbourhood_max)
    for (int i = 0; i < nlocal; i++)
      for (int k = 0; k < npartner[i]; k++) ratio[i][k] = 0.0;
  // a bond broken since planned keeps this entry: bound 0, never evaluated
  if (record) sref.assign(plan.size(), ScreenRef{0, 0, 0.0, 0.0, 0.0, 0.0});
  if (screened) {
    for (const size_t bi : todo) scan_bond(plan[bi], bi, commit, 0, A, B, P, Fs, Ss, rmax, rbelow);
  } else {
    for (size_t bi = 0; bi < plan.size(); bi++)
      scan_bond(plan[bi], bi, commit, record, A, B, P, Fs, Ss, rmax, rbelow);
  }
  if (record) {
    // the per-point reference: positions, intact volumes (a lost bond
    // changes it) and the load coefficients of this state
    double **x = atom->x;
    const double *vint = pair->intact_volume();
    xref.resize(3 * (size_t) nlocal);
    vref.resize(nlocal);
    pref.resize(3 * (size_t) nlocal);
    if (any_shear) fref.resize(9 * (size_t) nlocal);
    for (int i = 0; i < nlocal; i++) {
      for (int c = 0; c < 3; c++) xref[3 * i + c] = x[i][c];
      if (any_shear)
        for (int c = 0; c < 9; c++) fref[9 * i + c] = defgrad[i][c];
      vref[i] = vint[i];
      pref[3 * i] = P[i];
      pref[3 * i + 1] = Fs[i];
      pref[3 * i + 2] = Ss[i];
    }
    ref_valid = 1;
    ref_plan = plan_made;
  }
  rbelow_last = rbelow;
  double rmax_all;
  MPI_Allreduce(&rmax, &rmax_all, 1, MPI_DOUBLE, MPI_MAX, world);
  return rmax_all;
}

void FixPeriUnsatFracture::scan_bond(const PlanBond &b, size_t bi, int commit, int record,
                                     const double *A, const double *B, const double *P,
                                     const double *Fs, const double *Ss, double &rmax,
                                     double &rbelow)
{
  double **x = atom->x;
  tagint **partner = fix_bonds->partner;
  double **r0 = fix_bonds->r0;
  const double *const *work = fix_bonds->work;
  const double *const *emech = fix_bonds->emech;
  const double *const *tbond = fix_bonds->tbond;
  const int i = b.i, k = b.k, j = b.j, kr = b.kr;
  if (partner[i][k] <= 0) return;    // broken since planned
  double wc = b.wc, sc = b.sc, gc = b.gc;
  if (b.st0 > 0.0) {
    // tensile strength sigma_t0 + S_r s (Bishop's effective stress, chi = S_r)
    // over the stiffness: the critical stretch and tangential strain go
    // as sigma_t / E, the fracture energy as sigma_t^2 / E
    const double ft = 1.0 + 0.5 * (Ss[i] + Ss[j]) / b.st0;
    const double fe = 0.5 * (Fs[i] + Fs[j]);
    sc *= ft / fe;
    gc *= ft / fe;
    wc *= ft * ft / fe;
  }

  const double dx = x[j][0] - x[i][0], dy = x[j][1] - x[i][1], dz = x[j][2] - x[i][2];
  const double r = std::sqrt(dx * dx + dy * dy + dz * dz);
  const double rr = r0[i][k];
  const double e = r - rr;
  const double T = PairPeriUnsat::bond_force(b.om, rr, e, A[i] + A[j], B[i] + B[j]);
  const double em = PairPeriUnsat::mechanical_extension(rr, e, P[i] + P[j]);
  const double w = work[i][k] + 0.5 * (T + tbond[i][k]) * (em - emech[i][k]);
  if (commit) {
    fix_bonds->accept_state(i, k, w, em, T);
    if (kr >= 0) fix_bonds->accept_state(j, kr, w, em, T);
  }
  // the energy and stretch criteria break bonds in tension only; the
  // tangential one breaks a bond sliding across a crack whatever its
  // normal part (the step faces of a zigzag crack slide under compression)
  const double rw = (wc > 0.0 && em > 0.0) ? w / wc : 0.0;
  const double rs = (sc > 0.0 && em > 0.0) ? em / (rr * sc) : 0.0;
  const double pmean = 0.5 * (P[i] + P[j]);
  ScreenRef *ref = record ? &sref[bi] : nullptr;
  if (ref) {
    // the screen's slopes: |d e_m| <= |d eta| and, with t = (I - n n^T) R^T
    // eta, |d t| <= |d eta| + |dR| |eta| (doc/fix_peri_unsat_fracture.md)
    ref->i = i;
    ref->j = j;
    ref->mix = INFINITY;    // until an upper bound of the ratio below is known
    ref->a = ((sc > 0.0) ? 1.0 / (rr * sc) : 0.0) + ((gc > 0.0) ? 1.0 / (rr * gc) : 0.0);
    ref->b = (gc > 0.0) ? r / (rr * gc) : 0.0;
    ref->sig = 0.0;
    if (gc > 0.0) {
      const double *Fi = defgrad[i], *Fj = defgrad[j];
      if (Fi[18] != 0.0 && Fj[18] != 0.0) {
        double dsq = 0.0;
        for (int c = 0; c < 9; c++) dsq += (Fj[c] - Fi[c]) * (Fj[c] - Fi[c]);
        ref->sig = MAX(Fi[19], Fj[19]) - 0.5 * std::sqrt(dsq);
      }
    }
  }
  // the screen bounds a ratio that the work does not enter (the work is a
  // path integral over the checks); without F at an end it evaluates too
  const bool screenable = ref && wc <= 0.0 && (gc <= 0.0 || ref->sig > 0.0);
  if (gc > 0.0) {
    // a bond whose ratio is bounded below 1 does not break: its polar
    // decomposition is left out (the margin covers the iteration's and
    // the bound's round-off, about 1e-9 of a ratio)
    const double tb = tangential_bound(i, j, rr, slots[b.s].xi);
    if (tb >= 0.0) {
      const double bound = MAX(rw, mixed_ratio(rs, tb / gc));
      if (bound < 1.0 - 1.0e-6) {
        // kept for the largest ratio only if it might exceed the exact
        // ratios below 1 seen so far (those bonds are kept whatever the cutoff)
        if (bound > rbelow) unresolved.push_back({bound, rw, rs, gc, pmean, rr, i, j});
        if (screenable) ref->mix = bound;
        return;
      }
    }
  }
  const double rt = (gc > 0.0) ? tangential_strain(i, j, rr, pmean) / gc : 0.0;
  const double rmix = mixed_ratio(rs, rt);
  if (screenable) ref->mix = MAX(0.0, rmix);
  if (rw <= 0.0 && rmix <= 0.0) return;
  const double rb = MAX(rw, rmix);
  if (local) {
    ratio[i][k] = rb;
    if (kr >= 0) ratio[j][kr] = rb;
  }
  if (rb < 1.0) {
    rbelow = MAX(rbelow, rb);
  } else {
    hits.push_back({i, k, rb});
    if (kr >= 0) hits.push_back({j, kr, rb});
  }
  rmax = MAX(rmax, rb);
}

/* ----------------------------------------------------------------------
   the screen: the planned bonds a check evaluates, into todo, and needf
   (the points whose rotation they need); 0 if the check must evaluate every
   bond (no reference of this plan and loads, or the screen would evaluate
   more than half of the bonds).  It computes F of every point with a
   tangential criterion (K^-1 of the reference while the point keeps its
   bonds, anew where it lost one), g_i = |F_i - F_i,ref|_F, and per bond
     ratio <= mix + a |d eta| + b 2 Phi / (2 sig - Phi),
     d eta = (x_j - x_j,ref) - (x_i - x_i,ref),  Phi = (g_i + g_j) / 2 >= |dF_mean|
   (|d e_m| <= |d eta|; the polar factor's perturbation bound, as in the
   tangential bound, with Weyl's bound sigma_min >= sig - Phi at the current
   state; infinite where 2 sig <= Phi or an end has no F).  Collective.
------------------------------------------------------------------------- */

int FixPeriUnsatFracture::screen_select()
{
  const int nlocal = atom->nlocal, nall = nlocal + atom->nghost;
  int ok = screen_on && ref_valid && ref_plan == plan_made && sref.size() == plan.size() &&
      (int) vref.size() == nlocal;
  if (ok) {
    const double *P = pair->coef_P(), *Fs = pair->coef_F(), *Ss = pair->coef_S();
    for (int i = 0; i < nlocal && ok; i++)
      if (P[i] != pref[3 * i] || Fs[i] != pref[3 * i + 1] || Ss[i] != pref[3 * i + 2]) ok = 0;
  }
  int all_ok;
  MPI_Allreduce(&ok, &all_ok, 1, MPI_INT, MPI_MIN, world);
  if (!all_ok) {
    ref_valid = 0;
    return 0;
  }

  double **x = atom->x;
  const int *type = atom->type;
  grow_defgrad();
  needf.assign(nall, 0.0);
  dsh.assign(3 * (size_t) nall, 0.0);
  gsh.assign(nall, 0.0);
  for (int i = 0; i < nlocal; i++)
    for (int c = 0; c < 3; c++) dsh[3 * i + c] = x[i][c] - xref[3 * i + c];
  commvec = dsh.data();
  comm_what = COMM_VEC3;
  comm->forward_comm(this, 3);
  comm_what = COMM_SCALAR;
  if (any_shear) {
    // F of every point with a tangential criterion (N K^-1, K^-1 kept from
    // the reference while the point keeps its bonds), and |F - F_ref|
    for (int i = 0; i < nlocal; i++) {
      if (!shear_type[type[i]]) continue;
      if (!point_F(i, 0, 1)) {
        gsh[i] = INFINITY;
        continue;
      }
      const double *F = defgrad[i], *F0 = &fref[9 * (size_t) i];
      double q = 0.0;
      for (int c = 0; c < 9; c++) q += (F[c] - F0[c]) * (F[c] - F0[c]);
      gsh[i] = std::sqrt(q);
    }
    commvec = gsh.data();
    comm->forward_comm(this, 1);
  }

  todo.clear();
  for (size_t bi = 0; bi < sref.size(); bi++) {
    const ScreenRef &r = sref[bi];
    const double *ui = &dsh[3 * r.i], *uj = &dsh[3 * r.j];
    const double ex = uj[0] - ui[0], ey = uj[1] - ui[1], ez = uj[2] - ui[2];
    double bound = r.mix + r.a * std::sqrt(ex * ex + ey * ey + ez * ez);
    if (r.b > 0.0) {
      const double phi = 0.5 * (gsh[r.i] + gsh[r.j]);
      const double den = 2.0 * r.sig - phi;
      bound = (den > 0.0) ? bound + r.b * 2.0 * phi / den : INFINITY;
    }
    if (bound < 1.0 - 1.0e-6) continue;
    todo.push_back(bi);
    if (r.b > 0.0) needf[r.i] = needf[r.j] = 1.0;
  }
  bigint n[2] = {(bigint) todo.size(), (bigint) sref.size()}, nall_g[2];
  MPI_Allreduce(n, nall_g, 2, MPI_LMP_BIGINT, MPI_SUM, world);
  if (2 * nall_g[0] > nall_g[1]) return 0;    // a full check is as cheap, and a new reference
  nscreened++;
  nscreen_eval += nall_g[0];
  nscreen_planned += nall_g[1];
  // a ghost end's F is computed by its owner
  if (any_shear) comm->reverse_comm(this, 1);
  return 1;
}

/* ----------------------------------------------------------------------
   the scan's plan (see the header), made anew after the pair built its bond
   cache (at a neighbour build: the atoms may have new indices), a change of
   the atom counts, or init()
------------------------------------------------------------------------- */

void FixPeriUnsatFracture::update_plan()
{
  const int nlocal = atom->nlocal;
  if (plan_builds == pair->cache_builds() && plan_nlocal == nlocal && plan_nghost == atom->nghost)
    return;
  grow_slots();
  const int *type = atom->type;
  const int *mask = atom->mask;
  const tagint *tag = atom->tag;
  const int *npartner = fix_bonds->npartner;
  tagint **partner = fix_bonds->partner;
  double **r0 = fix_bonds->r0;
  double **cut = pair->cut;

  // the slots of the points with a tangential criterion
  slot_start.assign(nlocal + 1, 0);
  int n = 0;
  for (int i = 0; i < nlocal; i++) {
    slot_start[i] = n;
    if (shear_type[type[i]]) n += npartner[i];
  }
  slot_start[nlocal] = n;
  slots.resize(n);
  for (int i = 0; i < nlocal; i++) {
    if (!shear_type[type[i]]) continue;
    for (int k = 0; k < npartner[i]; k++) {
      PlanSlot &ps = slots[slot_start[i] + k];
      ps.j = -1;
      if (partner[i][k] <= 0) continue;
      ps.j = reference_bond(i, k, ps.xi, ps.w);
    }
  }

  // the breakable bonds; seen marks the slot of a local-local bond's other
  // end, which the scan does not visit again
  std::vector<int> seen_start(nlocal + 1, 0);
  for (int i = 0; i < nlocal; i++) seen_start[i + 1] = seen_start[i] + npartner[i];
  std::vector<char> seen(seen_start[nlocal], 0);
  plan.clear();
  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    const int itype = type[i];
    if (!breakable_type[itype]) continue;    // every bond of this point is unbreakable
    for (int k = 0; k < npartner[i]; k++) {
      if (partner[i][k] <= 0 || seen[seen_start[i] + k]) continue;
      const int j = fix_bonds->partner_index(i, k, "fix peri/unsat/fracture");
      if (!(mask[j] & groupbit)) continue;
      const int jtype = type[j];
      PlanBond b;
      b.wc = wcrit[itype][jtype];
      b.sc = scrit[itype][jtype];
      b.gc = gcrit[itype][jtype];
      if (b.wc <= 0.0 && b.sc <= 0.0 && b.gc <= 0.0) continue;    // unbreakable
      if (scatter[itype][jtype] != SCATTER_NONE) {
        const double f = bond_strength_factor(i, k, itype, jtype);
        b.wc *= f;
        b.sc *= f;
        b.gc *= f;
      }
      b.st0 = (slaw[itype][jtype] == STRENGTH_BISHOP) ? st0[itype][jtype] : 0.0;
      b.i = i;
      b.k = k;
      b.j = j;
      b.kr = -1;
      if (j < nlocal)
        for (int c = 0; c < npartner[j]; c++)
          if (std::abs(partner[j][c]) == tag[i]) {
            b.kr = c;
            seen[seen_start[j] + c] = 1;
            break;
          }
      b.s = shear_type[itype] ? slot_start[i] + k : -1;
      b.om = PeriUnsat::influence(pair->influence_kind, r0[i][k], cut[itype][jtype]);
      plan.push_back(b);
    }
  }
  plan_builds = pair->cache_builds();
  plan_made++;
  plan_nlocal = nlocal;
  plan_nghost = atom->nghost;
}

/* ----------------------------------------------------------------------
   the per-slot arrays at the size of the atoms and families; new rows hold
   no cached value
------------------------------------------------------------------------- */

void FixPeriUnsatFracture::destroy_slots()
{
  memory->destroy(ratio);
  memory->destroy(sfactor);
  memory->destroy(sfpartner);
  memory->destroy(sfowner);
}

void FixPeriUnsatFracture::grow_slots()
{
  if (atom->nmax <= nratio_rows && fix_bonds->maxpartner <= nratio_cols) return;
  destroy_slots();
  nratio_rows = atom->nmax;
  nratio_cols = fix_bonds->maxpartner;
  memory->create(ratio, nratio_rows, nratio_cols, "peri/unsat/fracture:ratio");
  memory->create(sfactor, nratio_rows, nratio_cols, "peri/unsat/fracture:sfactor");
  memory->create(sfpartner, nratio_rows, nratio_cols, "peri/unsat/fracture:sfpartner");
  memory->create(sfowner, nratio_rows, "peri/unsat/fracture:sfowner");
  for (int i = 0; i < nratio_rows; i++) sfowner[i] = 0;    // no atom has tag 0: drawn afresh
}

// the strength factor of bond k of local atom i: drawn once per bond and kept
// in its slot while the slot holds that bond (atoms are reordered only when
// neighbours are rebuilt, so a slot keeps its bond for many scans)
double FixPeriUnsatFracture::bond_strength_factor(int i, int k, int itype, int jtype)
{
  const tagint ti = atom->tag[i], tj = fix_bonds->partner[i][k];
  if (sfowner[i] != ti) {
    sfowner[i] = ti;
    for (int c = 0; c < nratio_cols; c++) sfpartner[i][c] = 0;
  }
  if (sfpartner[i][k] != tj) {
    sfactor[i][k] = strength_factor(ti, tj, itype, jtype);
    sfpartner[i][k] = tj;
  }
  return sfactor[i][k];
}

/* ---------------------------------------------------------------------- */

double FixPeriUnsatFracture::peek()
{
  return scan(0, 0);
}

bigint FixPeriUnsatFracture::evaluate(int do_break, int all_at_once, int screen, int current)
{
  const double rmax_all = scan(1, screen && all_at_once, current);
  const int nlocal = atom->nlocal;
  const tagint *tag = atom->tag;
  const int *mask = atom->mask;
  tagint **partner = fix_bonds->partner;

  // pass 2: break the bonds past their criterion; with 'sequential b' only
  // those within a fraction b of the most critical one (the rest are
  // re-evaluated after the next relaxation).  With 'select local' the most
  // critical one is that of the bond's neighbourhood (bonds with an end
  // within a horizon of either of its ends), so separate crack fronts
  // advance in the same pass.
  const double cutoff = all_at_once ? 1.0 : MAX(1.0, (1.0 - band) * rmax_all);
  if (local && !all_at_once) neighbourhood_max();
  // every cutoff is at least 1: only the bonds at or past their criterion
  // (hits) may break, the largest ratio below 1 is the scan's
  bigint nb = 0;
  double rkeep = rbelow_last;
  std::sort(hits.begin(), hits.end(), [](const Hit &a, const Hit &b) {
    return a.i < b.i || (a.i == b.i && a.k < b.k);
  });
  for (const Hit &h : hits) {
    const int i = h.i, k = h.k;
    double cut_ik = cutoff;
    if (local && !all_at_once) {
      const int j = fix_bonds->partner_index(i, k, "fix peri/unsat/fracture");
      cut_ik = MAX(1.0, (1.0 - band) * MAX(mnear[i], mnear[j]));
    }
    const bool over = h.ratio >= cut_ik;
    if (do_break && over) {
      const tagint jtag = partner[i][k];
      if (fix_bonds->break_bond(i, k) && tag[i] < jtag) nb++;
    } else {
      rkeep = MAX(rkeep, h.ratio);
    }
  }
  // the bonds left unresolved are kept (ratio < 1): the largest ratio needs
  // the exact values of those whose bound exceeds the largest so far
  auto last = std::partition(unresolved.begin(), unresolved.end(),
                             [rkeep](const Unresolved &u) { return u.bound > rkeep; });
  std::sort(unresolved.begin(), last,
            [](const Unresolved &a, const Unresolved &b) { return a.bound > b.bound; });
  for (auto u = unresolved.begin(); u != last; ++u) {
    if (u->bound <= rkeep) break;
    const double rmix = mixed_ratio(u->rs, tangential_strain(u->i, u->j, u->rr, u->pmean) / u->gc);
    if (u->rw > 0.0 || rmix > 0.0) rkeep = MAX(rkeep, MAX(u->rw, rmix));
  }
  double ratio_max;
  MPI_Allreduce(&rkeep, &ratio_max, 1, MPI_DOUBLE, MPI_MAX, world);
  max_ratio = ratio_max;
  if (do_break && loose_tol > 0.0) nb += break_loose();

  bigint nball;
  MPI_Allreduce(&nb, &nball, 1, MPI_LMP_BIGINT, MPI_SUM, world);
  nbroken_last = nball;
  nbroken_total += nball;

  // isolated points of the new bond set (the pair refreshes its cache lazily;
  // with current, its state waits for the caller's next force evaluation)
  if (nball > 0) {
    if (current) pair->sync_cache();
    else pair->compute_state();
  }
  const double *vint = pair->intact_volume();
  bigint niso = 0;
  for (int i = 0; i < nlocal; i++)
    if ((mask[i] & groupbit) && vint[i] <= 0.0) niso++;
  MPI_Allreduce(&niso, &nisolated, 1, MPI_LMP_BIGINT, MPI_SUM, world);
  return nball;
}

/* ----------------------------------------------------------------------
   bond k of local atom i in the reference state: its partner's index (local
   or ghost), the reference vector xi = X_j - X_i (minimum image) and the
   weight w = omega(r0) V_j of the shape tensor and deformation gradient
------------------------------------------------------------------------- */

int FixPeriUnsatFracture::reference_bond(int i, int k, double *xi, double &w) const
{
  const int j = fix_bonds->partner_index(i, k, "fix peri/unsat/fracture");
  reference_vector(i, j, xi);
  w = PeriUnsat::influence(pair->influence_kind, fix_bonds->r0[i][k],
                           pair->cut[atom->type[i]][atom->type[j]]) *
      atom->vfrac[j];
  return j;
}

// the reference vector xi = X_j - X_i of the bond i-j (minimum image)
void FixPeriUnsatFracture::reference_vector(int i, int j, double *xi) const
{
  double **x0 = atom->x0;
  for (int a = 0; a < 3; a++) xi[a] = x0[j][a] - x0[i][a];
  if (domain->xperiodic || domain->yperiodic || domain->zperiodic) domain->minimum_image(FLERR, xi);
}

/* ----------------------------------------------------------------------
   the loose-point rule: a point whose intact bonds span fewer dimensions
   than its reference family (a point hanging on a line or a plane of bonds,
   with no stiffness across them) loses its remaining breakable bonds, in
   rounds until no point is loose (breaking may leave a partner loose).  The
   flags are communicated so that both ends of a bond decide alike.
   Collective; returns the bonds broken on this rank (counted once, by the
   lower tag).
------------------------------------------------------------------------- */

bigint FixPeriUnsatFracture::break_loose()
{
  if (atom->nmax > nloose) {
    memory->destroy(looseflag);
    nloose = atom->nmax;
    memory->create(looseflag, nloose, "peri/unsat/fracture:loose");
  }
  const int *type = atom->type, *mask = atom->mask;
  const tagint *tag = atom->tag;
  const int *npartner = fix_bonds->npartner;
  tagint **partner = fix_bonds->partner;
  bigint nb = 0;
  for (int round = 0; round < 1000; round++) {
    const int nlocal = atom->nlocal;
    bigint found = 0;
    for (int i = 0; i < nlocal; i++) {
      looseflag[i] = 0.0;
      if (!(mask[i] & groupbit) || !breakable_type[type[i]]) continue;
      double Kref[9] = {0.0}, Kint[9] = {0.0};
      bool left = false;    // an intact breakable bond is left to break
      for (int k = 0; k < npartner[i]; k++) {
        double xi[3], w;
        const int j = reference_bond(i, k, xi, w);
        const bool intact = partner[i][k] > 0;
        for (int a = 0; a < 3; a++)
          for (int b = 0; b < 3; b++) {
            Kref[3 * a + b] += w * xi[a] * xi[b];
            if (intact) Kint[3 * a + b] += w * xi[a] * xi[b];
          }
        if (intact && breakable(type[i], type[j]) && (mask[j] & groupbit)) left = true;
      }
      if (left && PeriUnsat::spanned_dimensions(Kint, loose_tol) <
                      PeriUnsat::spanned_dimensions(Kref, loose_tol)) {
        looseflag[i] = 1.0;
        found++;
      }
    }
    bigint all;
    MPI_Allreduce(&found, &all, 1, MPI_LMP_BIGINT, MPI_SUM, world);
    if (all == 0) break;
    commvec = looseflag;
    comm_what = COMM_SCALAR;
    comm->forward_comm(this, 1);
    for (int i = 0; i < nlocal; i++) {
      if (!(mask[i] & groupbit)) continue;
      for (int k = 0; k < npartner[i]; k++) {
        const tagint jtag = partner[i][k];
        if (jtag <= 0) continue;
        const int j = fix_bonds->partner_index(i, k, "fix peri/unsat/fracture");
        if (!(looseflag[i] > 0.0 || looseflag[j] > 0.0)) continue;
        if (!(mask[j] & groupbit) || !breakable(type[i], type[j])) continue;
        if (fix_bonds->break_bond(i, k) && tag[i] < jtag) nb++;
      }
    }
  }
  return nb;
}

/* ----------------------------------------------------------------------
   per-bond strength factor, mean 1: Weibull with modulus m, scaled by
   1/Gamma(1 + 1/m), or normal with the coefficient of variation, truncated at
   3 standard deviations.  Uniform numbers come from a 64-bit mix (splitmix64)
   of the seed, the lower and the higher tag and a draw counter, so the factor
   is the same on every rank, for both ends of the bond and after a restart.
   Per point: each point draws one factor (its tag with 0) and a bond takes
   the smaller of its two ends' (weakest link: a weak point is a flaw).
------------------------------------------------------------------------- */

static inline uint64_t mix64(uint64_t z)
{
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

static inline double uniform01(uint64_t seed, uint64_t a, uint64_t b, uint64_t draw)
{
  const uint64_t h = mix64(mix64(mix64(mix64(seed) ^ a) ^ b) ^ draw);
  return ((double) (h >> 11) + 0.5) * (1.0 / 9007199254740992.0);    // in (0, 1)
}

double FixPeriUnsatFracture::draw_factor(uint64_t a, uint64_t b, int kind, double p) const
{
  if (kind == SCATTER_WEIBULL) {
    const double u = uniform01(seed, a, b, 0);
    return std::pow(-std::log(u), 1.0 / p) / std::tgamma(1.0 + 1.0 / p);
  }
  for (uint64_t draw = 0;; draw += 2) {    // Box-Muller, redrawn outside 3 sigma
    const double u1 = uniform01(seed, a, b, draw), u2 = uniform01(seed, a, b, draw + 1);
    const double z = std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * MY_PI * u2);
    if (std::fabs(z) <= 3.0) return 1.0 + p * z;
  }
}

double FixPeriUnsatFracture::strength_factor(tagint ti, tagint tj, int itype, int jtype) const
{
  const uint64_t a = (uint64_t) MIN(std::abs(ti), std::abs(tj));
  const uint64_t b = (uint64_t) MAX(std::abs(ti), std::abs(tj));
  const int kind = scatter[itype][jtype];
  const double p = spar[itype][jtype];
  // a point's draw pairs its tag with 0, which no bond's (lower, higher) pair has
  if (spoint[itype][jtype]) return MIN(draw_factor(a, 0, kind, p), draw_factor(b, 0, kind, p));
  return draw_factor(a, b, kind, p);
}

/* ----------------------------------------------------------------------
   mnear[i] = max criterion ratio of the bonds with an end within the family
   of i (i included), for local and ghost atoms: two forward communications
------------------------------------------------------------------------- */

void FixPeriUnsatFracture::neighbourhood_max()
{
  if (atom->nmax > nmaxatom) {
    nmaxatom = atom->nmax;
    memory->destroy(mbond);
    memory->destroy(mnear);
    memory->create(mbond, nmaxatom, "peri/unsat/fracture:mbond");
    memory->create(mnear, nmaxatom, "peri/unsat/fracture:mnear");
  }
  const int nlocal = atom->nlocal;
  const int *npartner = fix_bonds->npartner;
  tagint **partner = fix_bonds->partner;
  for (int i = 0; i < nlocal; i++) {
    double m = 0.0;
    for (int k = 0; k < npartner[i]; k++) m = MAX(m, ratio[i][k]);
    mbond[i] = m;
  }
  commvec = mbond;
  comm->forward_comm(this, 1);
  for (int i = 0; i < nlocal; i++) {
    double m = mbond[i];
    for (int k = 0; k < npartner[i]; k++) {
      const int j = atom->map(std::abs(partner[i][k]));
      if (j >= 0) m = MAX(m, mbond[j]);
    }
    mnear[i] = m;
  }
  commvec = mnear;
  comm->forward_comm(this, 1);
}

int FixPeriUnsatFracture::pack_forward_comm(int n, int *list, double *buf, int, int *)
{
  if (comm_what == COMM_DEFGRAD) {
    int m = 0;
    for (int i = 0; i < n; i++)
      for (int c = 0; c < NDEFGRAD; c++) buf[m++] = defgrad[list[i]][c];
    return m;
  }
  if (comm_what == COMM_VEC3) {
    int m = 0;
    for (int i = 0; i < n; i++)
      for (int c = 0; c < 3; c++) buf[m++] = commvec[3 * list[i] + c];
    return m;
  }
  for (int i = 0; i < n; i++) buf[i] = commvec[list[i]];
  return n;
}

void FixPeriUnsatFracture::unpack_forward_comm(int n, int first, double *buf)
{
  if (comm_what == COMM_DEFGRAD) {
    int m = 0;
    for (int i = first; i < first + n; i++)
      for (int c = 0; c < NDEFGRAD; c++) defgrad[i][c] = buf[m++];
    return;
  }
  if (comm_what == COMM_VEC3) {
    int m = 0;
    for (int i = first; i < first + n; i++)
      for (int c = 0; c < 3; c++) commvec[3 * i + c] = buf[m++];
    return;
  }
  for (int i = 0; i < n; i++) commvec[first + i] = buf[i];
}

// the screen's needf of the ghosts, to their owners
int FixPeriUnsatFracture::pack_reverse_comm(int n, int first, double *buf)
{
  for (int i = 0; i < n; i++) buf[i] = needf[first + i];
  return n;
}

void FixPeriUnsatFracture::unpack_reverse_comm(int n, int *list, double *buf)
{
  for (int i = 0; i < n; i++) needf[list[i]] = MAX(needf[list[i]], buf[i]);
}

/* ----------------------------------------------------------------------
   nonlocal deformation gradient of every local atom over its intact bonds,
     F_i = (sum_j w_ij eta_ij (x) xi_ij) K_i^-1,  K_i = sum_j w_ij xi_ij (x) xi_ij,
   w_ij = omega(r0) V_j (the correspondence model's F; Silling et al. 2007),
   and the rotation R_i of F_i = R_i U_i; then sent to the ghosts.  Where the
   intact bonds do not span three dimensions, F is the identity across them.
------------------------------------------------------------------------- */

void FixPeriUnsatFracture::deformation_gradients(int grad)
{
  grow_defgrad();
  if (grad) kcache.assign(10 * (size_t) atom->nlocal, 0.0);
  for (int i = 0; i < atom->nlocal; i++) point_gradient(i, grad, 0);
  comm_what = COMM_DEFGRAD;
  comm->forward_comm(this, NDEFGRAD);
  comm_what = COMM_SCALAR;
}

void FixPeriUnsatFracture::grow_defgrad()
{
  if (atom->nmax > ndefgrad) {
    ndefgrad = atom->nmax;
    memory->destroy(defgrad);
    memory->create(defgrad, ndefgrad, NDEFGRAD, "peri/unsat/fracture:defgrad");
  }
}

/* ----------------------------------------------------------------------
   F, R and the bound of sigma_min of local point i into defgrad[i]
   (point_F, then point_polar); with grad, also the point's K^-1 into
   kcache; with cached, K^-1 from kcache if the point keeps the bonds of
   the reference (the same numbers).  point_F returns 0 (and sets F[18] = 0)
   where the point has no F
------------------------------------------------------------------------- */

void FixPeriUnsatFracture::point_gradient(int i, int grad, int cached)
{
  if (point_F(i, grad, cached)) point_polar(i);
}

int FixPeriUnsatFracture::point_F(int i, int grad, int cached)
{
  double **x = atom->x;
  const int *npartner = fix_bonds->npartner;
  tagint **partner = fix_bonds->partner;
  double *F = defgrad[i];
  F[18] = F[19] = 0.0;
  if (!shear_type[atom->type[i]]) return 0;    // no bond of this point has a tangential criterion
  const PlanSlot *ps = slots.data() + slot_start[i];
  double N[9] = {0.0}, Kinv[9], add = 0.0;
  const bool reuse = cached && pair->intact_volume()[i] == vref[i];
  if (reuse) {
    for (int c = 0; c < 9; c++) Kinv[c] = kcache[10 * i + c];
    add = kcache[10 * i + 9];
    if (!(add >= 0.0)) return 0;    // no intact bond, or K singular at the reference
  }
  double K[9] = {0.0};
  for (int k = 0; k < npartner[i]; k++) {
    if (partner[i][k] <= 0) continue;
    const double *xi = ps[k].xi;
    const double w = ps[k].w;
    const int j = ps[k].j;
    const double eta[3] = {x[j][0] - x[i][0], x[j][1] - x[i][1], x[j][2] - x[i][2]};
    for (int a = 0; a < 3; a++)
      for (int b = 0; b < 3; b++) {
        if (!reuse) K[3 * a + b] += w * xi[a] * xi[b];
        N[3 * a + b] += w * eta[a] * xi[b];
      }
  }
  if (!reuse) {
    if (grad) kcache[10 * i + 9] = -1.0;
    if (!PeriUnsat::inverse3(K, Kinv, 1e-6)) {
      // the intact bonds do not span three dimensions (a point torn out of
      // its layer keeps bonds in a plane, or along a line): F is measured in
      // the directions they span and is the identity across them, by adding
      // beta s I to both K and N (s = tr K / 3, beta = 1e-10: the bias in the
      // spanned directions is O(beta))
      add = 1.0e-10 * (K[0] + K[4] + K[8]) / 3.0;
      if (!(add > 0.0)) return 0;    // no intact bond at all
      for (int c = 0; c < 9; c += 4) K[c] += add;
      if (!PeriUnsat::inverse3(K, Kinv, 1e-30)) return 0;
    }
    if (grad) {
      for (int c = 0; c < 9; c++) kcache[10 * i + c] = Kinv[c];
      kcache[10 * i + 9] = add;
    }
  }
  if (add > 0.0)
    for (int c = 0; c < 9; c += 4) N[c] += add;
  for (int a = 0; a < 3; a++)
    for (int b = 0; b < 3; b++) {
      double sum = 0.0;
      for (int c = 0; c < 3; c++) sum += N[3 * a + c] * Kinv[3 * c + b];
      F[3 * a + b] = sum;
    }
  return 1;
}

void FixPeriUnsatFracture::point_polar(int i)
{
  double *F = defgrad[i];
  F[18] = F[19] = 0.0;
  if (PeriUnsat::polar_rotation(F, F + 9)) F[18] = 1.0;
  // sigma_min(F) >= 1 / |F^-1|_2 >= 1 / |F^-1|_F (tangential_bound)
  double Finv[9];
  if (PeriUnsat::inverse3(F, Finv, 1e-300)) {
    double q = 0.0;
    for (int c = 0; c < 9; c++) q += Finv[c] * Finv[c];
    F[19] = 1.0 / std::sqrt(q);
  }
}

/* ----------------------------------------------------------------------
   tangential strain of bond i-j: |delta - (delta . n) n| / r0, with
     delta = R^T eta - (1 - P) xi,
   R the rotation of the mean deformation gradient (F_i + F_j)/2 of its ends,
   P = S_r s / (3K) their mean free-shrinkage strain, n = xi / r0.  A rigid
   motion, free shrinkage and any rotation of the neighbourhood give 0; the
   ends of a bond across an opened crack give the opening.  Symmetric in i
   and j (delta_ji = -delta_ij exactly), so both ranks decide alike.  0 where
   either end has no intact bond.
------------------------------------------------------------------------- */

double FixPeriUnsatFracture::tangential_strain(int i, int j, double rr, double pmean) const
{
  const double *Fi = defgrad[i], *Fj = defgrad[j];
  if (Fi[18] == 0.0 || Fj[18] == 0.0) return 0.0;
  double Fm[9], R[9];
  for (int c = 0; c < 9; c++) Fm[c] = 0.5 * (Fi[c] + Fj[c]);
  if (!PeriUnsat::polar_rotation(Fm, R)) return 0.0;
  double **x = atom->x;
  double xi[3];
  reference_vector(i, j, xi);
  const double eta[3] = {x[j][0] - x[i][0], x[j][1] - x[i][1], x[j][2] - x[i][2]};
  double d[3], n[3];
  for (int a = 0; a < 3; a++) {
    d[a] = R[a] * eta[0] + R[3 + a] * eta[1] + R[6 + a] * eta[2] - (1.0 - pmean) * xi[a];
    n[a] = xi[a] / rr;
  }
  const double dnorm = d[0] * n[0] + d[1] * n[1] + d[2] * n[2];
  const double t[3] = {d[0] - dnorm * n[0], d[1] - dnorm * n[1], d[2] - dnorm * n[2]};
  return std::sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]) / rr;
}

/* ----------------------------------------------------------------------
   an upper bound of tangential_strain(i, j, r0, .) without the polar
   decomposition of the bond's mean gradient Fm = (F_i + F_j) / 2; i local.
   With n = xi / r0 and R = polar(Fm), t = (I - n n^T) R^T eta (the free
   shrinkage (1 - P) xi has no part across n), so with R_i = polar(F_i)
     |t| <= |(I - n n^T) R_i^T eta| + |R - R_i|_2 |eta|,
   and by the perturbation bound of the polar factor (Higham, Functions of
   Matrices, 2008, thm. 8.9) with Weyl's bound sigma_min(Fm) >= s_i - D,
     |R - R_i|_F <= 2 |Fm - F_i|_F / (sigma_min(Fm) + sigma_min(F_i))
                 <= 2 D / (2 s_i - D),  D = |F_j - F_i|_F / 2,
   s_i a lower bound of sigma_min(F_i).  Exact (0) where either end has no
   F; -1 where the bound does not hold (2 s_i <= 2 D: compute exactly).
------------------------------------------------------------------------- */

double FixPeriUnsatFracture::tangential_bound(int i, int j, double rr, const double *xi) const
{
  const double *Fi = defgrad[i], *Fj = defgrad[j];
  if (Fi[18] == 0.0 || Fj[18] == 0.0) return 0.0;
  double dsq = 0.0;
  for (int c = 0; c < 9; c++) dsq += (Fj[c] - Fi[c]) * (Fj[c] - Fi[c]);
  const double D = 0.5 * std::sqrt(dsq), si = Fi[19];
  if (!(si > D)) return -1.0;
  double **x = atom->x;
  const double eta[3] = {x[j][0] - x[i][0], x[j][1] - x[i][1], x[j][2] - x[i][2]};
  const double *Ri = Fi + 9;
  double d[3], n[3];
  for (int a = 0; a < 3; a++) {
    d[a] = Ri[a] * eta[0] + Ri[3 + a] * eta[1] + Ri[6 + a] * eta[2];
    n[a] = xi[a] / rr;
  }
  const double dn = d[0] * n[0] + d[1] * n[1] + d[2] * n[2];
  const double t[3] = {d[0] - dn * n[0], d[1] - dn * n[1], d[2] - dn * n[2]};
  const double eabs = std::sqrt(eta[0] * eta[0] + eta[1] * eta[1] + eta[2] * eta[2]);
  return (std::sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]) + 2.0 * D / (2.0 * si - D) * eabs) /
      rr;
}

/* ---------------------------------------------------------------------- */

double FixPeriUnsatFracture::compute_vector(int n)
{
  if (n == 0) return (double) nbroken_total;
  if (n == 1) return (double) nbroken_last;
  if (n == 2) return (double) nisolated;
  return max_ratio;
}
