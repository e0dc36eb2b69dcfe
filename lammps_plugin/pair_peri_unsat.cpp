/* ----------------------------------------------------------------------
   peri-unsat: pair_style peri/unsat

   Energy of point i (volume V_i, weighted volume m_i, dilatation theta_i):
     W_i = K_i theta^2/2 + (15 G_i / 2 m) sum_j omega (e^d_ij)^2 nu V_j + sigma_i theta_i
   with K_i = f(s_i) K, G_i = f(s_i) G (f = 1 unless the type has a stiffness
   law) and sigma_i = S_r(s_i) s_i >= 0 the suction stress, so suction lowers the
   energy of contraction and the soil shrinks (the paper's eq. 7 has the
   opposite sign).  E = sum_i V_i W_i and F = -dE/dy exactly, including atoms
   with broken bonds (the weighted volume m_i stays at its reference value,
   which adds the (2m - m_intact) term below; it vanishes when m_intact = m).

   The scalar force state, tension positive:
     t_ij = omega (r0 A_i + e B_i),
     A_i = 3 (K_i theta + sigma)/m - 15 G_i theta (2m - m_intact)/(3 m^2),
     B_i = 15 G_i / m,
   and the force on i from bond ij is nu V_i V_j (t_ij + t_ji) (y_j - y_i)/r.
------------------------------------------------------------------------- */

#include "pair_peri_unsat.h"

#include "atom.h"
#include "citeme.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix_peri_unsat_bonds.h"
#include "fix_peri_unsat_suction.h"
#include "force.h"
#include "lattice.h"
#include "memory.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "peri_unsat_math.h"
#include "update.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#ifdef _OPENMP
#include <omp.h>
#endif

using namespace LAMMPS_NS;
using namespace PeriUnsat;

// the two bond loops of every evaluation in versions for AVX-512 and AVX2 as
// well, chosen when the plugin loads (x86-64 with GCC or clang; elsewhere the
// one version).  With -ffp-contract=off (CMakeLists.txt) every version does
// the same IEEE operations in the same order, so all give the same bits.
#if defined(__x86_64__) && defined(__has_attribute)
#if __has_attribute(target_clones)
#define PERI_UNSAT_VECTOR_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#endif
#endif
#ifndef PERI_UNSAT_VECTOR_CLONES
#define PERI_UNSAT_VECTOR_CLONES
#endif
#if defined(__GNUC__)
#define PERI_UNSAT_ALWAYS_INLINE __attribute__((always_inline))
#else
#define PERI_UNSAT_ALWAYS_INLINE
#endif

static inline int thread_id()
{
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

static const char cite_peri_unsat[] =
    "pair_style peri/unsat (peri-unsat plugin): the linear peridynamic solid of\n\n"
    "@Article{Silling2007,\n"
    " author = {S. A. Silling and M. Epton and O. Weckner and J. Xu and E. Askari},\n"
    " title = {Peridynamic States and Constitutive Modeling},\n"
    " journal = {J.~Elasticity},\n"
    " year = 2007,\n"
    " volume = 88,\n"
    " pages = {151--184}\n"
    "}\n\n"
    "with the suction stress of the desiccation model in: Coupled Analysis of Desiccation\n"
    "Cracking in Unsaturated Soils through a Non-Local Mathematical Formulation\n"
    "(see the plugin's doc/model.md for where it departs from that paper)\n\n";

/* ---------------------------------------------------------------------- */

PairPeriUnsat::PairPeriUnsat(LAMMPS *lmp) : Pair(lmp)
{
  if (lmp->citeme) lmp->citeme->add(cite_peri_unsat);
  single_enable = 0;
  restartinfo = 1;
  one_coeff = 0;
  manybody_flag = 1;
  no_virial_fdotr_compute = 1;
  centroidstressflag = CENTROID_NOTAVAIL;
  comm_forward = 5;    // A_i, B_i, sigma_i/3K_i, stiffness factor, S_r s of ghost partners
  comm_reverse = 6;    // contact stiffness bounds of ghost atoms (stiffness_bound)
  comm_mode = COMM_COEF;
  nmax_stiff = 0;
  gstiff = kstiff = sstiff = nullptr;

  bulk = shear = vg_sa = vg_n = vg_s1 = vg_s2 = nullptr;
  shrink_law = nullptr;
  shrink_kappa = shrink_e0 = shrink_pat = nullptr;
  stiff_law = nullptr;
  stiff_alpha = stiff_beta = stiff_pref = nullptr;
  cut = nullptr;
  influence_kind = INF_INVERSE;
  lc_partial = 0.0;
  lc_from_lattice = 0;
  fix_bonds = nullptr;
  fix_suction = nullptr;
  families_built = 0;
  suction_created = 0;
  creating_fix = 0;
  contact_on = 0;
  c_sh = r_sh = 0.0;
  neval = 0;

  nmax = 0;
  theta = damage = coefA = coefB = coefP = mintact = vintact = mfrozen = gfrozen = devsum = nullptr;
  frozen = nullptr;
  maxdev = 0;
  cache_nlocal = -1;
  cache_version = -1;
  ncache = maxcache = maxstart = 0;
  bstart = bj = bk = nullptr;
  br0 = bwv = be = brinv = nullptr;
}

/* ---------------------------------------------------------------------- */

PairPeriUnsat::~PairPeriUnsat()
{
  if (copymode) return;
  if (fix_bonds && modify->get_fix_by_id(FIX_BONDS_ID)) modify->delete_fix(FIX_BONDS_ID);
  if (fix_suction && modify->get_fix_by_id(FIX_SUCTION_ID)) modify->delete_fix(FIX_SUCTION_ID);

  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(cutsq);
    memory->destroy(cut);
    memory->destroy(bulk);
    memory->destroy(shear);
    memory->destroy(vg_sa);
    memory->destroy(vg_n);
    memory->destroy(vg_s1);
    memory->destroy(vg_s2);
    memory->destroy(shrink_law);
    memory->destroy(shrink_kappa);
    memory->destroy(shrink_e0);
    memory->destroy(shrink_pat);
    memory->destroy(stiff_law);
    memory->destroy(stiff_alpha);
    memory->destroy(stiff_beta);
    memory->destroy(stiff_pref);
    memory->destroy(frozen);
  }
  destroy_peratom();
  memory->destroy(devsum);
  memory->destroy(bstart);
  memory->destroy(bj);
  memory->destroy(bk);
  memory->destroy(br0);
  memory->destroy(bwv);
  memory->destroy(be);
  memory->destroy(brinv);
  memory->destroy(gstiff);
  memory->destroy(kstiff);
  memory->destroy(sstiff);
}

/* ---------------------------------------------------------------------- */

PairPeriUnsat *PairPeriUnsat::find(LAMMPS *lmp)
{
  Pair *p = lmp->force->pair_match("peri/unsat", 1);
  if (!p) p = lmp->force->pair_match("peri/unsat/omp", 1);
  return dynamic_cast<PairPeriUnsat *>(p);
}

PairPeriUnsat *PairPeriUnsat::require(LAMMPS *lmp, const std::string &who)
{
  auto *pair = find(lmp);
  if (!pair)
    lmp->error->all(FLERR, "{} requires pair_style peri/unsat; the current pair style is {}", who,
                    lmp->force->pair_style ? lmp->force->pair_style : "none");
  return pair;
}

/* ---------------------------------------------------------------------- */

double PairPeriUnsat::saturation(int itype, double s) const
{
  return van_genuchten(s, vg_sa[itype], vg_n[itype], vg_s1[itype], vg_s2[itype]);
}

double PairPeriUnsat::suction_stress(int itype, double s) const
{
  return PeriUnsat::suction_stress(s, vg_sa[itype], vg_n[itype], vg_s1[itype], vg_s2[itype]);
}

double PairPeriUnsat::isotropic_stress(int itype, double s) const
{
  if (shrink_law[itype] == SHRINK_BBM)
    return bulk[itype] * stiffness_factor(itype, s) * shrink_kappa[itype] /
        (1.0 + shrink_e0[itype]) * std::log1p(MAX(s, 0.0) / shrink_pat[itype]);
  return suction_stress(itype, s);
}

double PairPeriUnsat::stiffness_factor(int itype, double s) const
{
  if (stiff_law[itype] != STIFF_OH || !(s > 0.0)) return 1.0;
  // 1 + alpha (s / p_ref) S_e^beta, S_e = (1 + (s/sa)^n)^-m: the logarithm of
  // S_e without overflow, and s S_e^beta as one exponential
  const double n = vg_n[itype], m = 1.0 - 1.0 / n;
  const double t = n * std::log(s / vg_sa[itype]);
  const double log_se = -m * (t > 30.0 ? t + std::log1p(std::exp(-t)) : std::log1p(std::exp(t)));
  return 1.0 + stiff_alpha[itype] / stiff_pref[itype] *
      std::exp(std::log(s) + stiff_beta[itype] * log_se);
}

/* ---------------------------------------------------------------------- */

void PairPeriUnsat::destroy_peratom()
{
  memory->destroy(theta);
  memory->destroy(damage);
  memory->destroy(coefA);
  memory->destroy(coefB);
  memory->destroy(coefP);
  memory->destroy(mintact);
  memory->destroy(vintact);
  memory->destroy(mfrozen);
  memory->destroy(gfrozen);
  memory->destroy(sigs);
  memory->destroy(sigv);
  memory->destroy(sigt);
  memory->destroy(coefF);
  memory->destroy(coefS);
  sig_valid = 0;
}

/* ---------------------------------------------------------------------- */

void PairPeriUnsat::grow_peratom()
{
  if (atom->nmax <= nmax) return;
  nmax = atom->nmax;
  destroy_peratom();
  memory->create(theta, nmax, "peri/unsat:theta");
  memory->create(damage, nmax, "peri/unsat:damage");
  memory->create(coefF, nmax, "peri/unsat:coefF");
  memory->create(coefS, nmax, "peri/unsat:coefS");
  memory->create(sigs, nmax, "peri/unsat:sigs");
  memory->create(sigv, nmax, "peri/unsat:sigv");
  memory->create(sigt, nmax, "peri/unsat:sigt");
  memory->create(coefA, nmax, "peri/unsat:coefA");
  memory->create(coefB, nmax, "peri/unsat:coefB");
  memory->create(coefP, nmax, "peri/unsat:coefP");
  memory->create(mintact, nmax, "peri/unsat:mintact");
  memory->create(vintact, nmax, "peri/unsat:vintact");
  memory->create(mfrozen, nmax, "peri/unsat:mfrozen");
  memory->create(gfrozen, nmax, "peri/unsat:gfrozen");
  cache_nlocal = -1;    // force a cache rebuild
}

/* ----------------------------------------------------------------------
   flatten the intact bonds of local atoms into CSR arrays with resolved
   partner indices; valid until the next reneighbor (breaks are followed by
   refresh_cache).  A bond between two local atoms is stored once, at its
   lower index, and acts on both ends; a bond to a ghost is stored on the
   local side only (the rank owning the ghost handles the other end).
------------------------------------------------------------------------- */

void PairPeriUnsat::build_cache()
{
  const int nlocal = atom->nlocal;
  const int *type = atom->type;
  const int *npartner = fix_bonds->npartner;
  tagint **partner = fix_bonds->partner;
  double **r0 = fix_bonds->r0;

  if (nlocal + 1 > maxstart) {
    maxstart = nlocal + 1;
    memory->destroy(bstart);
    memory->create(bstart, maxstart, "peri/unsat:bstart");
  }
  int n = 0;
  for (int i = 0; i < nlocal; i++)
    for (int k = 0; k < npartner[i]; k++)
      if (partner[i][k] > 0) n++;
  if (n > maxcache) {
    maxcache = n + n / 8 + 16;
    memory->destroy(bj);
    memory->destroy(bk);
    memory->destroy(br0);
    memory->destroy(bwv);
    memory->destroy(be);
    memory->destroy(brinv);
    memory->create(bj, maxcache, "peri/unsat:bj");
    memory->create(bk, maxcache, "peri/unsat:bk");
    memory->create(br0, maxcache, "peri/unsat:br0");
    memory->create(bwv, maxcache, "peri/unsat:bwv");
    memory->create(be, maxcache, "peri/unsat:be");
    memory->create(brinv, maxcache, "peri/unsat:brinv");
  }

  n = 0;
  for (int i = 0; i < nlocal; i++) {
    bstart[i] = n;
    const int itype = type[i];
    for (int k = 0; k < npartner[i]; k++) {
      if (partner[i][k] <= 0) continue;
      const int j = fix_bonds->partner_index(i, k, "pair_style peri/unsat");
      // a bond between two frozen points never stretches: family_sums keeps
      // its share of the deviatoric energy
      if (frozen[itype] && frozen[type[j]]) continue;
      if (j < nlocal && j < i) continue;    // stored at the other end
      const double delta = cut[itype][type[j]];
      const double r0b = r0[i][k];
      bj[n] = j;
      bk[n] = k;
      br0[n] = r0b;
      bwv[n] = influence(influence_kind, r0b, delta) * partial_volume(r0b, delta, lc_partial);
      n++;
    }
    family_sums(i);
  }
  bstart[nlocal] = n;
  ncache = n;
  cache_nlocal = nlocal;
  // the entries by partner, in the cache's order (so by owner)
  const int nall = nlocal + atom->nghost;
  tstart.assign(nall + 1, 0);
  for (int b = 0; b < n; b++) tstart[bj[b] + 1]++;
  for (int a = 0; a < nall; a++) tstart[a + 1] += tstart[a];
  tentry.resize(n);
  towner.resize(n);
  std::vector<int> fill(tstart.begin(), tstart.end() - 1);
  for (int i = 0; i < nlocal; i++)
    for (int b = bstart[i]; b < bstart[i + 1]; b++) {
      const int t = fill[bj[b]]++;
      tentry[t] = b;
      towner[t] = i;
    }
  cache_version = fix_bonds->bond_version;
  ncache_builds++;
  fix_bonds->clear_break_log();
  kbase.clear();    // the masses' base was made for other indices
  fam_changed.assign(nlocal, 0);
}

/* ----------------------------------------------------------------------
   the sums over the intact family of local atom i: the weighted volume of
   its intact bonds, their partners' volume (and the damage from it), and
   the share of its bonds to frozen points if it is frozen itself (e = 0:
   they add nothing to theta and their force acts on held points only; their
   deviatoric energy, omega V_j (theta_i r0 / 3)^2, comes from mfrozen)
------------------------------------------------------------------------- */

void PairPeriUnsat::family_sums(int i)
{
  const int *type = atom->type;
  const double *vfrac = atom->vfrac;
  const int *npartner = fix_bonds->npartner;
  tagint **partner = fix_bonds->partner;
  double **r0 = fix_bonds->r0;
  const int itype = type[i];
  double msum = 0.0, vsum = 0.0, mff = 0.0, gff = 0.0;
  for (int k = 0; k < npartner[i]; k++) {
    if (partner[i][k] <= 0) continue;
    const int j = fix_bonds->partner_index(i, k, "pair_style peri/unsat");
    const double delta = cut[itype][type[j]];
    const double r0b = r0[i][k];
    const double wn =
        influence(influence_kind, r0b, delta) * partial_volume(r0b, delta, lc_partial);
    msum += wn * vfrac[j] * r0b * r0b;
    vsum += vfrac[j];
    if (frozen[itype] && frozen[type[j]]) {
      mff += wn * vfrac[j] * r0b * r0b;
      gff += wn * r0b * vfrac[j];
    }
  }
  mintact[i] = msum;
  vintact[i] = vsum;
  mfrozen[i] = mff;
  gfrozen[i] = gff;
  const double vref = fix_bonds->vref[i];
  damage[i] = (vref > 0.0) ? 1.0 - vsum / vref : 0.0;
}

/* ----------------------------------------------------------------------
   follow the bonds broken since the cache was built, given as (local atom,
   slot): the entry of each keeps its place with weight 0 and slot -1, so the
   sums over the cache (dilatation, forces, energy, virial, stiffness bound)
   add exact zeros for it and give the numbers of a rebuilt cache (with
   threads, to round-off: the split of the atoms stays that of the build);
   bond_springs leaves it out.  The family sums of the broken bonds' local
   ends are taken again.  An entry stored at the other end (a local partner
   of lower index) is reached from that end's slot, which breaks in the same
   evaluation.
------------------------------------------------------------------------- */

void PairPeriUnsat::refresh_cache(const std::vector<std::array<int, 2>> &broken)
{
  for (const auto &ik : broken) {
    const int i = ik[0], k = ik[1];
    for (int b = bstart[i]; b < bstart[i + 1]; b++)
      if (bk[b] == k) {
        bwv[b] = 0.0;
        bk[b] = -1;
        break;
      }
  }
  std::vector<int> ends;
  ends.reserve(broken.size());
  for (const auto &ik : broken) ends.push_back(ik[0]);
  std::sort(ends.begin(), ends.end());
  ends.erase(std::unique(ends.begin(), ends.end()), ends.end());
  if ((int) fam_changed.size() != atom->nlocal) fam_changed.assign(atom->nlocal, 0);
  for (const int i : ends) {
    family_sums(i);
    fam_changed[i] = 1;
  }
  cache_version = fix_bonds->bond_version;
  fix_bonds->clear_break_log();
}

/* ---------------------------------------------------------------------- */

void PairPeriUnsat::sync_cache()
{
  if (!fix_bonds || !fix_bonds->built)
    error->all(FLERR, "pair_style peri/unsat: bond families were not built before the force call");
  grow_peratom();
  if (neighbor->ago == 0 || cache_nlocal != atom->nlocal) {
    build_cache();
    bound_eval = -1;
  } else if (cache_version != fix_bonds->bond_version) {
    const auto *broken = fix_bonds->break_log();
    if (broken) refresh_cache(*broken);
    else build_cache();
    bound_eval = -1;
  }
}

void PairPeriUnsat::compute_state()
{
  state_passes(false);
}

// compute_state; with bound (and one thread), stiffness_bound's first pass
// over the bonds in the dilatation's, its factors sent with the coefficients
void PairPeriUnsat::state_passes(bool bound)
{
  if (!fix_bonds || !fix_bonds->built)
    error->all(FLERR, "pair_style peri/unsat: bond families were not built before the force call");

  const int nlocal = atom->nlocal;
  const int *type = atom->type;
  const double *wvolume = fix_bonds->wvolume;
  const double *suction = fix_suction->suction;

  sync_cache();

  // pass 1: extensions and dilatation theta_i = (3/m) sum omega r0 e nu V_j

  const int nth = thread_ranges(nlocal);
  bound_fusing = (bound && nth == 1) ? bound_request : 0;
  bound_rows_only = bound_fusing && bound_rows_possible(bound_fusing);
  if (nth == 1) {
    for (int i = 0; i < nlocal; i++) theta[i] = 0.0;
    if (bound_fusing) {
      bound_start();
      theta_range_bound(0, nlocal, theta);
    } else {
      theta_range(0, nlocal, theta);
    }
  } else {
    double *buf = thread_buffer(nth, 1, nlocal);
#pragma omp parallel num_threads(nth)
    {
      const int t = thread_id();
      double *out = buf + (size_t) t * nlocal;
      for (int i = trange[t]; i < nlocal; i++) out[i] = 0.0;
      theta_range(trange[t], trange[t + 1], out);
#pragma omp barrier
      for (int i = trange[t]; i < trange[t + 1]; i++) {
        double sum = 0.0;
        for (int u = 0; u <= t; u++) sum += buf[(size_t) u * nlocal + i];
        theta[i] = sum;
      }
    }
  }

  // the isotropic stress of a point changes only with its suction (once per
  // load step): it is kept with the suction and type it was computed for
  const int fresh = sig_valid;
  sig_valid = 1;
  int renewed = !fresh;
#pragma omp parallel for num_threads(nth) if (nth > 1) schedule(static) reduction(| : renewed)
  for (int i = 0; i < nlocal; i++) {
    const int itype = type[i];
    const double m = wvolume[i];
    if (!fresh || sigs[i] != suction[i] || sigt[i] != itype) {
      renewed = 1;
      sigv[i] = isotropic_stress(itype, suction[i]);
      coefF[i] = stiffness_factor(itype, suction[i]);
      coefS[i] = suction_stress(itype, suction[i]);
      sigs[i] = suction[i];
      sigt[i] = itype;
    }
    const double K = bulk[itype] * coefF[i], G = shear[itype] * coefF[i];
    const double sig = sigv[i];
    const double thi = 3.0 * theta[i] / m;
    theta[i] = thi;
    coefA[i] = 3.0 * (K * thi + sig) / m - 5.0 * G * thi * (2.0 * m - mintact[i]) / (m * m);
    coefB[i] = 15.0 * G / m;
    coefP[i] = sig / (3.0 * K);
  }
  if (renewed) coef_version++;

  comm->forward_comm(this);
  if (bound_fusing) bound_factors();
  if (bound_rows_only) bound_select_rows();
}

/* ----------------------------------------------------------------------
   thread t's share of the local atoms: contiguous ranges with about equal
   numbers of cached bonds (needs the bond cache of this nlocal)
------------------------------------------------------------------------- */

int PairPeriUnsat::thread_ranges(int nlocal)
{
  const int nth = MAX(1, MIN(nthreads, nlocal));
  trange.assign(nth + 1, nlocal);
  trange[0] = 0;
  const double per = static_cast<double>(bstart[nlocal]) / nth;
  for (int t = 1; t < nth; t++) {
    const int target = static_cast<int>(t * per);
    const int first = static_cast<int>(std::lower_bound(bstart, bstart + nlocal, target) - bstart);
    trange[t] = MAX(first, trange[t - 1]);
  }
  return nth;
}

double *PairPeriUnsat::thread_buffer(int nth, int width, int nlocal)
{
  const size_t need = (size_t) nth * width * nlocal;
  if (tbuf.size() < need) tbuf.resize(need + need / 8);
  return tbuf.data();
}

/* ----------------------------------------------------------------------
   pass 1 over the local atoms [lo, hi): extensions and 1/r of their cached
   bonds, and the sums omega r0 e nu V into th[i] and th[j] (unscaled)
------------------------------------------------------------------------- */

template <bool BOUND>
PERI_UNSAT_ALWAYS_INLINE inline void PairPeriUnsat::theta_loop(int lo, int hi, double *th)
{
  const int nlocal = atom->nlocal;
  const double *__restrict vfrac = atom->vfrac;
  const double *__restrict xx = atom->x[0];    // atom->x is one contiguous block
  const int *__restrict jb = bj;
  const double *__restrict r0b = br0;
  const double *__restrict wv = bwv;
  double *__restrict eb = be;
  double *__restrict rinv = brinv;
  for (int i = lo; i < hi; i++) {
    const double xi = xx[3 * i], yi = xx[3 * i + 1], zi = xx[3 * i + 2];
    const double Vi = vfrac[i];
    const int b0 = bstart[i], b1 = bstart[i + 1];
    // the lengths first, in a loop of its own without stores to atoms, so
    // that the compiler can take the square roots and divisions in vector
    // registers; then the sums in the order of the bonds
    for (int b = b0; b < b1; b++) {
      const int j = jb[b];
      const double dx = xx[3 * j] - xi, dy = xx[3 * j + 1] - yi, dz = xx[3 * j + 2] - zi;
      eb[b] = dx * dx + dy * dy + dz * dz;
    }
    for (int b = b0; b < b1; b++) {
      const double r = std::sqrt(eb[b]);
      eb[b] = r - r0b[b];
      // 1 / inf = 0 where two points coincide
      rinv[b] = 1.0 / ((r > 0.0) ? r : HUGE_VAL);
    }
    double thi = 0.0;
    // the bound's first pass (stiffness_bound): the sums omega nu r0 V of
    // both ends and S_i
    double gi = 0.0, sx = 0.0, sy = 0.0, sz = 0.0;
    if (BOUND) {
      gi = gstiff[i];
      sx = sstiff[3 * i];
      sy = sstiff[3 * i + 1];
      sz = sstiff[3 * i + 2];
    }
    for (int b = b0; b < b1; b++) {
      const int j = jb[b];
      const double c = wv[b] * r0b[b] * eb[b];
      thi += c * vfrac[j];
      if (j < nlocal) th[j] += c * Vi;
      if (BOUND) {
        const double t = wv[b] * r0b[b];
        gi += t * vfrac[j];
        const double sr = wv[b] * Vi * vfrac[j] * r0b[b] * rinv[b];
        const double nx = (xx[3 * j] - xi) * sr, ny = (xx[3 * j + 1] - yi) * sr,
                     nz = (xx[3 * j + 2] - zi) * sr;
        sx += nx;
        sy += ny;
        sz += nz;
        if (j < nlocal) {
          gstiff[j] += t * Vi;
          sstiff[3 * j] -= nx;
          sstiff[3 * j + 1] -= ny;
          sstiff[3 * j + 2] -= nz;
        }
      }
    }
    th[i] += thi;
    if (BOUND) {
      gstiff[i] = gi;
      sstiff[3 * i] = sx;
      sstiff[3 * i + 1] = sy;
      sstiff[3 * i + 2] = sz;
    }
  }
}

PERI_UNSAT_VECTOR_CLONES
void PairPeriUnsat::theta_range(int lo, int hi, double *th)
{
  theta_loop<false>(lo, hi, th);
}

PERI_UNSAT_VECTOR_CLONES
void PairPeriUnsat::theta_range_bound(int lo, int hi, double *th)
{
  theta_loop<true>(lo, hi, th);
}

/* ----------------------------------------------------------------------
   pass 2 over the local atoms [lo, hi): bond forces nu V_i V_j (t_ij + t_ji)
   along the bond into fo (3 per atom); with EFLAG the deviatoric sums into
   dev; with VFLAG the global virial into v and, if va is given, the per-atom
   virial into va (6 per atom).  One loop for every case, made once per case,
   so that the case of most evaluations (neither energy nor virial) is a loop
   the compiler can keep in registers
------------------------------------------------------------------------- */

// one bond's share in the stiffness bound of one of its ends: the row bound
// k and, with blocks, the block (the spring block 2 |A| = 2 ka n n^T + 2 g
// (I - n n^T), and the dilatation terms of the families of the other end
// along n); ka its spring stiffness, g = |T| / r, wr = omega nu V_i V_j r0,
// gso and gbo the other end's factors, u = n
static PERI_UNSAT_ALWAYS_INLINE inline void bound_add(double &k, double *block, double ka,
                                                      double g, double wr, double gso,
                                                      double gbo, const double *u)
{
  k += 2.0 * (ka + g + wr * gso);
  if (block) PeriUnsat::sym6_add(block, 2.0 * (ka - g) + wr * gbo, u, 2.0 * g);
}

template <bool EFLAG, bool VFLAG, bool BOUND>
PERI_UNSAT_ALWAYS_INLINE inline void PairPeriUnsat::force_loop(int lo, int hi,
                                                                double *__restrict fo,
                                                                double *__restrict dev,
                                                                double *__restrict va,
                                                                double *__restrict v)
{
  const int nlocal = atom->nlocal;
  const double *__restrict vfrac = atom->vfrac;
  const double *__restrict xx = atom->x[0];
  const int *__restrict jb = bj;
  const double *__restrict eb = be, *__restrict r0v = br0, *__restrict wv = bwv,
               *__restrict rinv = brinv, *__restrict cA = coefA, *__restrict cB = coefB,
               *__restrict th = theta;
  // the bound's second pass (stiffness_bound): row bounds into kstiff,
  // blocks into bstiff
  double *__restrict ks = kstiff, *__restrict blk = bstiff.data();
  const double *__restrict gs = gstiff;
  const double *__restrict gb = gstiff + nmax_stiff;
  const bool with_blocks = BOUND && bound_fusing == 2;
  for (int i = lo; i < hi; i++) {
    const double xi = xx[3 * i], yi = xx[3 * i + 1], zi = xx[3 * i + 2];
    const double Ai = cA[i], Bi = cB[i], Vi = vfrac[i];
    const double thi3 = EFLAG ? th[i] / 3.0 : 0.0;
    double fx = 0.0, fy = 0.0, fz = 0.0, devi = 0.0;
    double ki = 0.0, gi = 0.0, gbi = 0.0, bi[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    if (BOUND) {
      ki = ks[i];
      gi = gs[i];
      if (with_blocks) {
        gbi = gb[i];
        for (int c = 0; c < 6; c++) bi[c] = blk[6 * i + c];
      }
    }
    const int b1 = bstart[i + 1];
    for (int b = bstart[i]; b < b1; b++) {
      const int j = jb[b];
      const double wVV = wv[b] * Vi * vfrac[j];
      const double T = bond_force(wVV, r0v[b], eb[b], Ai + cA[j], Bi + cB[j]);
      const double s = T * rinv[b];
      const double dx = xx[3 * j] - xi, dy = xx[3 * j + 1] - yi, dz = xx[3 * j + 2] - zi;
      if (BOUND) {
        const double ri = rinv[b];
        const double ka = wVV * (Bi + cB[j]), g = std::fabs(T) * ri, wr = wVV * r0v[b];
        const double u[3] = {dx * ri, dy * ri, dz * ri};
        double *bj6 = with_blocks ? blk + 6 * j : nullptr;
        bound_add(ki, with_blocks ? bi : nullptr, ka, g, wr, gs[j], with_blocks ? gb[j] : 0.0, u);
        if (j < nlocal) bound_add(ks[j], bj6, ka, g, wr, gi, gbi, u);
      }
      const double sx = s * dx, sy = s * dy, sz = s * dz;
      fx += sx;
      fy += sy;
      fz += sz;
      const bool both = j < nlocal;
      if (both) {
        fo[3 * j] -= sx;
        fo[3 * j + 1] -= sy;
        fo[3 * j + 2] -= sz;
      }
      if (EFLAG) {
        const double edi = eb[b] - thi3 * r0v[b];
        devi += wv[b] * vfrac[j] * edi * edi;
        if (both) {
          const double edj = eb[b] - th[j] / 3.0 * r0v[b];
          dev[j] += wv[b] * Vi * edj * edj;
        }
      }
      if (VFLAG) {
        // r_ij (x) F_ij for a bond held here whole, half of it for a ghost bond
        const double h = both ? 1.0 : 0.5;
        const double vb[6] = {-h * sx * dx, -h * sy * dy, -h * sz * dz,
                              -h * sx * dy, -h * sx * dz, -h * sy * dz};
        for (int c = 0; c < 6; c++) v[c] += vb[c];
        if (va) {
          const double share = both ? 0.5 : 1.0;
          for (int c = 0; c < 6; c++) va[6 * i + c] += share * vb[c];
          if (both)
            for (int c = 0; c < 6; c++) va[6 * j + c] += 0.5 * vb[c];
        }
      }
    }
    fo[3 * i] += fx;
    fo[3 * i + 1] += fy;
    fo[3 * i + 2] += fz;
    if (EFLAG) dev[i] += devi + mfrozen[i] * thi3 * thi3;
    if (BOUND) {
      ks[i] = ki;
      if (with_blocks)
        for (int c = 0; c < 6; c++) blk[6 * i + c] = bi[c];
    }
  }
}

PERI_UNSAT_VECTOR_CLONES
void PairPeriUnsat::force_range_plain(int lo, int hi, double *fo)
{
  force_loop<false, false, false>(lo, hi, fo, nullptr, nullptr, nullptr);
}

PERI_UNSAT_VECTOR_CLONES
void PairPeriUnsat::force_range_bound(int lo, int hi, double *fo)
{
  force_loop<false, false, true>(lo, hi, fo, nullptr, nullptr, nullptr);
}

// with the bound's second pass where this evaluation takes it along
void PairPeriUnsat::force_range(int lo, int hi, int eflag, int vflag, double *fo, double *dev,
                                double *va, double *v)
{
  if (bound_fusing && !bound_rows_only) {
    if (!eflag && !vflag) force_range_bound(lo, hi, fo);
    else if (!vflag) force_loop<true, false, true>(lo, hi, fo, dev, nullptr, nullptr);
    else if (!eflag) force_loop<false, true, true>(lo, hi, fo, nullptr, va, v);
    else force_loop<true, true, true>(lo, hi, fo, dev, va, v);
    return;
  }
  if (!eflag && !vflag) force_range_plain(lo, hi, fo);
  else if (!vflag) force_loop<true, false, false>(lo, hi, fo, dev, nullptr, nullptr);
  else if (!eflag) force_loop<false, true, false>(lo, hi, fo, nullptr, va, v);
  else force_loop<true, true, false>(lo, hi, fo, dev, va, v);
}

/* ---------------------------------------------------------------------- */

void PairPeriUnsat::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);
  neval++;
  state_passes(bound_request != 0);

  const int nlocal = atom->nlocal;
  const int *type = atom->type;
  const double *vfrac = atom->vfrac;
  const double *wvolume = fix_bonds->wvolume;

  // pass 2: bond forces nu V_i V_j (t_ij + t_ji) along the bond, energy, virial

  double *dev = nullptr;
  if (eflag) {
    dev = be_dev_scratch();
    for (int i = 0; i < nlocal; i++) dev[i] = 0.0;
  }
  double *va = (vflag_atom && nlocal > 0) ? vatom[0] : nullptr;
  double v[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  double *ff = atom->f[0];

  const int nth = static_cast<int>(trange.size()) - 1;    // compute_state's split
  if (nth == 1) {
    force_range(0, nlocal, eflag, vflag, ff, dev, va, v);
    if (bound_fusing) {
      const bool rows_only = bound_rows_only;
      if (rows_only) bound_rows_pass();
      bound_finish();
      bound_commit(rows_only);
      bound_eval = neval;
      bound_request = 0;
    }
  } else {
    // per thread: forces (3), deviatoric sums (1), per-atom virial (6)
    const int width = 3 + (eflag ? 1 : 0) + (va ? 6 : 0);
    double *buf = thread_buffer(nth, width, nlocal);
    std::vector<double> vt(6 * nth, 0.0);
#pragma omp parallel num_threads(nth)
    {
      const int t = thread_id();
      double *fo = buf + (size_t) t * width * nlocal;
      double *dv = eflag ? fo + 3 * (size_t) nlocal : nullptr;
      double *vv = va ? fo + (3 + (eflag ? 1 : 0)) * (size_t) nlocal : nullptr;
      const int lo = trange[t], hi = trange[t + 1];
      for (int i = 3 * lo; i < 3 * nlocal; i++) fo[i] = 0.0;
      if (dv)
        for (int i = lo; i < nlocal; i++) dv[i] = 0.0;
      if (vv)
        for (int i = 6 * lo; i < 6 * nlocal; i++) vv[i] = 0.0;
      force_range(lo, hi, eflag, vflag, fo, dv, vv, &vt[6 * t]);
#pragma omp barrier
      for (int u = 0; u <= t; u++) {
        const double *fu = buf + (size_t) u * width * nlocal;
        for (int i = 3 * lo; i < 3 * hi; i++) ff[i] += fu[i];
        if (dv)
          for (int i = lo; i < hi; i++) dev[i] += fu[3 * (size_t) nlocal + i];
        if (vv) {
          const double *vu = fu + (3 + (eflag ? 1 : 0)) * (size_t) nlocal;
          for (int i = 6 * lo; i < 6 * hi; i++) va[i] += vu[i];
        }
      }
    }
    for (int t = 0; t < nth; t++)
      for (int c = 0; c < 6; c++) v[c] += vt[6 * t + c];
  }

  if (vflag_global)
    for (int c = 0; c < 6; c++) virial[c] += v[c];

  if (eflag) {
    std::vector<double> et(nth, 0.0);
#pragma omp parallel num_threads(nth) if (nth > 1)
    {
      const int t = thread_id();
      double esum = 0.0;
      for (int i = trange[t]; i < trange[t + 1]; i++) {
        const int itype = type[i];
        const double thi = theta[i];
        const double sig = sigv[i];    // compute_state's, of this suction
        const double w = coefF[i] * (0.5 * bulk[itype] * thi * thi +
                                     7.5 * shear[itype] / wvolume[i] * dev[i]) + sig * thi;
        esum += vfrac[i] * w;
        if (eflag_atom) eatom[i] += vfrac[i] * w;
      }
      et[t] = esum;
    }
    if (eflag_global)
      for (int t = 0; t < nth; t++) eng_vdwl += et[t];
  }

  if (contact_on) compute_contact();
}

/* ----------------------------------------------------------------------
   short-range repulsion between points that share no intact bond (paper
   eq. 21 with Silling-Askari's reference-safe distance):
     |f| = c_sh V_i V_j (1 - r/d),  d = min(0.9 |X_j - X_i|, 2 r_sh),  r < d
   so it vanishes in the reference configuration.  Energy c_sh V_i V_j d (1 - r/d)^2 / 2.
------------------------------------------------------------------------- */

void PairPeriUnsat::compute_contact()
{
  double **x = atom->x;
  double **f = atom->f;
  const double *vfrac = atom->vfrac;
  const int nlocal = atom->nlocal;
  const int newton_pair = force->newton_pair;

  for (const int c : contact_unbonded()) {
    {
      const int i = cpair[2 * c], j = cpair[2 * c + 1];
      const double delx = x[i][0] - x[j][0], dely = x[i][1] - x[j][1], delz = x[i][2] - x[j][2];
      const double rsq = delx * delx + dely * dely + delz * delz;
      const double d = cdist[c];
      if (rsq >= d * d) continue;
      if (ccounted_version != cpair_version || !ccounted[c]) ncontact_outside++;
      const double r = std::sqrt(rsq);
      const double gap = 1.0 - r / d;
      const double cvv = c_sh * vfrac[i] * vfrac[j];
      const double fpair = (r > 0.0) ? cvv * gap / r : 0.0;
      f[i][0] += delx * fpair;
      f[i][1] += dely * fpair;
      f[i][2] += delz * fpair;
      if (newton_pair || j < nlocal) {
        f[j][0] -= delx * fpair;
        f[j][1] -= dely * fpair;
        f[j][2] -= delz * fpair;
      }
      const double evdwl = eflag_either ? 0.5 * cvv * d * gap * gap : 0.0;
      if (evflag) ev_tally(i, j, nlocal, newton_pair, evdwl, 0.0, fpair, delx, dely, delz);
    }
  }
}

/* ----------------------------------------------------------------------
   the contact candidates of the current neighbour list: rebuilt after every
   build of the list.  Each atom stays within skin/2 of where it was at the
   build, so two positions of one atom between builds differ by at most skin,
   and a pair farther apart than the reach + 2 skin when the candidates are
   taken cannot come within the reach before the next build.
------------------------------------------------------------------------- */

void PairPeriUnsat::contact_candidates()
{
  if (cpair_list == list && cpair_builds == ncache_builds && cpair_inum == list->inum) return;
  double **x = atom->x, **x0 = atom->x0;
  const int *type = atom->type;
  const int periodic = domain->xperiodic || domain->yperiodic || domain->zperiodic;
  const double dmax = 2.0 * r_sh;
  const double reach = 1.1 * 2.0 * r_sh + 2.0 * neighbor->skin, reachsq = reach * reach;
  const tagint *tag = atom->tag;
  const int *npartner = fix_bonds->npartner;
  tagint **partner = fix_bonds->partner;
  cpair.clear();
  cdist.clear();
  cslot.clear();
  cpair_version++;
  for (int ii = 0; ii < list->inum; ii++) {
    const int i = list->ilist[ii];
    const int *jlist = list->firstneigh[i];
    for (int jj = 0; jj < list->numneigh[i]; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      if (frozen[type[i]] && frozen[type[j]]) continue;    // would act on held points only
      const double dx = x[i][0] - x[j][0], dy = x[i][1] - x[j][1], dz = x[i][2] - x[j][2];
      if (dx * dx + dy * dy + dz * dz >= reachsq) continue;
      double d0[3] = {x0[i][0] - x0[j][0], x0[i][1] - x0[j][1], x0[i][2] - x0[j][2]};
      if (periodic) domain->minimum_image(FLERR, d0);
      cpair.push_back(i);
      cpair.push_back(j);
      cdist.push_back(MIN(0.9 * std::sqrt(d0[0] * d0[0] + d0[1] * d0[1] + d0[2] * d0[2]), dmax));
      int slot = -1;
      for (int k = 0; k < npartner[i] && slot < 0; k++)
        if (partner[i][k] == tag[j] || partner[i][k] == -tag[j]) slot = k;
      cslot.push_back(slot);
    }
  }
  cpair_list = list;
  cpair_builds = ncache_builds;
  cpair_inum = list->inum;
  cfree_version = -1;
}

/* ----------------------------------------------------------------------
   the contact candidates without an intact bond (an intact bond keeps a
   pair out of contact), in the candidates' order: made anew from the slots
   whenever a bond broke since (a partner entry of a broken bond is the
   negative tag)
------------------------------------------------------------------------- */

const std::vector<int> &PairPeriUnsat::contact_unbonded()
{
  contact_candidates();
  if (cfree_version == fix_bonds->bond_version) return cfree;
  tagint **partner = fix_bonds->partner;
  const int ncand = static_cast<int>(cslot.size());
  cfree.clear();
  for (int c = 0; c < ncand; c++) {
    const int k = cslot[c];
    if (k < 0 || partner[cpair[2 * c]][k] <= 0) cfree.push_back(c);
  }
  cfree_version = fix_bonds->bond_version;
  return cfree;
}

/* ----------------------------------------------------------------------
   per-atom scratch for the deviatoric sums (reuses vintact's allocation size)
------------------------------------------------------------------------- */

double *PairPeriUnsat::be_dev_scratch()
{
  if (nmax > maxdev) {
    memory->destroy(devsum);
    maxdev = nmax;
    memory->create(devsum, maxdev, "peri/unsat:devsum");
  }
  return devsum;
}

/* ---------------------------------------------------------------------- */

void PairPeriUnsat::allocate()
{
  allocated = 1;
  const int n = atom->ntypes + 1;
  memory->create(setflag, n, n, "pair:setflag");
  memory->create(cutsq, n, n, "pair:cutsq");
  memory->create(cut, n, n, "pair:cut");
  memory->create(bulk, n, "pair:bulk");
  memory->create(shear, n, "pair:shear");
  memory->create(vg_sa, n, "pair:vg_sa");
  memory->create(vg_n, n, "pair:vg_n");
  memory->create(vg_s1, n, "pair:vg_s1");
  memory->create(vg_s2, n, "pair:vg_s2");
  memory->create(frozen, n, "pair:frozen");
  memory->create(shrink_law, n, "pair:shrink_law");
  memory->create(shrink_kappa, n, "pair:shrink_kappa");
  memory->create(shrink_e0, n, "pair:shrink_e0");
  memory->create(shrink_pat, n, "pair:shrink_pat");
  memory->create(stiff_law, n, "pair:stiff_law");
  memory->create(stiff_alpha, n, "pair:stiff_alpha");
  memory->create(stiff_beta, n, "pair:stiff_beta");
  memory->create(stiff_pref, n, "pair:stiff_pref");
  for (int i = 0; i < n; i++) {
    frozen[i] = 0;
    shrink_law[i] = SHRINK_PAPER;
    shrink_kappa[i] = shrink_e0[i] = 0.0;
    shrink_pat[i] = 1.0;
    stiff_law[i] = STIFF_CONSTANT;
    stiff_alpha[i] = stiff_beta[i] = 0.0;
    stiff_pref[i] = 1.0;
    bulk[i] = shear[i] = 0.0;
    vg_sa[i] = 20.0e3;
    vg_n[i] = 2.0;
    vg_s1[i] = 0.0;
    vg_s2[i] = 1.0;
    for (int j = 0; j < n; j++) {
      setflag[i][j] = 0;
      cut[i][j] = 0.0;
      cutsq[i][j] = 0.0;
    }
  }
}

/* ----------------------------------------------------------------------
   pair_style peri/unsat [influence inverse|unit|gaussian] [partial no|lattice|<spacing>]
                         [contact c_sh r_sh | contact no]
------------------------------------------------------------------------- */

void PairPeriUnsat::settings(int narg, char **arg)
{
  influence_kind = INF_INVERSE;
  lc_partial = 0.0;
  lc_from_lattice = 0;
  contact_on = 0;
  c_sh = r_sh = 0.0;
  frozen_spec.clear();
  int iarg = 0;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "influence") == 0) {
      if (iarg + 2 > narg) utils::missing_cmd_args(FLERR, "pair_style peri/unsat influence", error);
      if (strcmp(arg[iarg + 1], "inverse") == 0) influence_kind = INF_INVERSE;
      else if (strcmp(arg[iarg + 1], "unit") == 0) influence_kind = INF_UNIT;
      else if (strcmp(arg[iarg + 1], "gaussian") == 0) influence_kind = INF_GAUSSIAN;
      else
        error->all(FLERR,
                   "pair_style peri/unsat: unknown influence function '{}'; use inverse, unit "
                   "or gaussian",
                   arg[iarg + 1]);
      iarg += 2;
    } else if (strcmp(arg[iarg], "partial") == 0) {
      if (iarg + 2 > narg) utils::missing_cmd_args(FLERR, "pair_style peri/unsat partial", error);
      if (strcmp(arg[iarg + 1], "no") == 0) {
        lc_partial = 0.0;
      } else if (strcmp(arg[iarg + 1], "lattice") == 0) {
        lc_from_lattice = 1;
      } else {
        lc_partial = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
        if (lc_partial <= 0.0)
          error->all(FLERR,
                     "pair_style peri/unsat: partial-volume spacing {} must be positive (or use "
                     "'partial no' / 'partial lattice')",
                     lc_partial);
      }
      iarg += 2;
    } else if (strcmp(arg[iarg], "contact") == 0) {
      if (iarg + 2 <= narg && strcmp(arg[iarg + 1], "no") == 0) {
        contact_on = 0;
        iarg += 2;
        continue;
      }
      if (iarg + 3 > narg) utils::missing_cmd_args(FLERR, "pair_style peri/unsat contact", error);
      c_sh = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
      r_sh = utils::numeric(FLERR, arg[iarg + 2], false, lmp);
      if (!(c_sh > 0.0))
        error->all(FLERR, "pair_style peri/unsat: contact constant c_sh = {} must be positive",
                   c_sh);
      if (!(r_sh > 0.0))
        error->all(FLERR, "pair_style peri/unsat: contact radius r_sh = {} must be positive",
                   r_sh);
      contact_on = 1;
      iarg += 3;
    } else if (strcmp(arg[iarg], "frozen") == 0) {
      if (iarg + 2 > narg) utils::missing_cmd_args(FLERR, "pair_style peri/unsat frozen", error);
      frozen_spec = arg[iarg + 1];
      iarg += 2;
    } else {
      error->all(FLERR,
                 "pair_style peri/unsat: unknown keyword '{}'; expected influence, partial, "
                 "contact or frozen",
                 arg[iarg]);
    }
  }
}

/* ----------------------------------------------------------------------
   pair_coeff I I K G delta [sa n S1 S2]   material of type I
   pair_coeff I J delta                    horizon of I-J bonds (I != J), 0 = none
------------------------------------------------------------------------- */

void PairPeriUnsat::coeff(int narg, char **arg)
{
  sig_valid = 0;    // the law of a type may change
  if (narg < 3) utils::missing_cmd_args(FLERR, "pair_coeff peri/unsat", error);
  if (!allocated) allocate();

  int ilo, ihi, jlo, jhi;
  utils::bounds(FLERR, arg[0], 1, atom->ntypes, ilo, ihi, error);
  utils::bounds(FLERR, arg[1], 1, atom->ntypes, jlo, jhi, error);

  // optional trailing keywords, after the material values, in any order:
  // 'shrink paper' | 'shrink bbm kappa_s e0 p_at', 'stiff constant' | 'stiff oh
  // alpha beta p_ref'
  int law = SHRINK_PAPER, slaw = STIFF_CONSTANT;
  double kappa = 0.0, e0 = 0.0, pat = 1.0, alpha = 0.0, beta = 0.0, pref = 1.0;
  int first_kw = narg;
  for (int a = 2; a < narg; a++)
    if (strcmp(arg[a], "shrink") == 0 || strcmp(arg[a], "stiff") == 0) {
      first_kw = a;
      break;
    }
  auto positive = [&](const char *word, const char *what, const char *why) {
    const double v = utils::numeric(FLERR, word, false, lmp);
    if (!(v > 0.0) || !std::isfinite(v))
      error->all(FLERR, "pair_coeff peri/unsat: {} = {} must be positive ({})", what, word, why);
    return v;
  };
  for (int a = first_kw; a < narg;) {
    const bool shrink = strcmp(arg[a], "shrink") == 0;
    if (!shrink && strcmp(arg[a], "stiff") != 0)
      error->all(FLERR, "pair_coeff peri/unsat: unknown keyword '{}' after the material values; "
                 "expected shrink or stiff", arg[a]);
    if (a + 1 >= narg)
      error->all(FLERR, shrink ? "pair_coeff peri/unsat: shrink needs a law: 'shrink paper' or "
                                 "'shrink bbm kappa_s e0 p_at'"
                               : "pair_coeff peri/unsat: stiff needs a law: 'stiff constant' or "
                                 "'stiff oh alpha beta p_ref'");
    const char *name = arg[a + 1];
    if (shrink && strcmp(name, "paper") == 0) {
      law = SHRINK_PAPER;
      a += 2;
    } else if (!shrink && strcmp(name, "constant") == 0) {
      slaw = STIFF_CONSTANT;
      a += 2;
    } else if (shrink && strcmp(name, "bbm") == 0) {
      if (a + 5 > narg)
        error->all(FLERR, "pair_coeff peri/unsat: 'shrink bbm' takes kappa_s e0 p_at");
      law = SHRINK_BBM;
      kappa = positive(arg[a + 2], "shrink bbm kappa_s",
                       "the swelling index for suction, e.g. 0.01-0.1 for a clay");
      e0 = positive(arg[a + 3], "shrink bbm e0", "the initial void ratio");
      pat = positive(arg[a + 4], "shrink bbm p_at", "the reference pressure, atmospheric: 100 kPa");
      a += 5;
    } else if (!shrink && strcmp(name, "oh") == 0) {
      if (a + 5 > narg)
        error->all(FLERR, "pair_coeff peri/unsat: 'stiff oh' takes alpha beta p_ref");
      slaw = STIFF_OH;
      alpha = utils::numeric(FLERR, arg[a + 2], false, lmp);
      beta = utils::numeric(FLERR, arg[a + 3], false, lmp);
      if (!(alpha >= 0.0) || !std::isfinite(alpha))
        error->all(FLERR, "pair_coeff peri/unsat: stiff oh alpha = {} must be >= 0 (the "
                   "stiffening per unit of s / p_ref at full saturation)", arg[a + 2]);
      if (!(beta >= 0.0) || !std::isfinite(beta))
        error->all(FLERR, "pair_coeff peri/unsat: stiff oh beta = {} must be >= 0 (the "
                   "exponent of the effective saturation: 1 for sands, 2 for fine-grained "
                   "soils)", arg[a + 3]);
      pref = positive(arg[a + 4], "stiff oh p_ref", "the reference pressure: 1 kPa in Oh et al.");
      a += 5;
    } else if (shrink) {
      error->all(FLERR, "pair_coeff peri/unsat: unknown shrinkage law '{}'; expected paper or "
                 "bbm", name);
    } else {
      error->all(FLERR, "pair_coeff peri/unsat: unknown stiffness law '{}'; expected constant "
                 "or oh", name);
    }
  }
  narg = first_kw;    // the keywords' words are not material values

  const int nval = narg - 2;
  if ((law != SHRINK_PAPER || slaw != STIFF_CONSTANT) && nval == 1)
    error->all(FLERR, "pair_coeff peri/unsat: a shrinkage or stiffness law belongs to a type's "
               "material (pair_coeff I I K G delta ...), not to a cross-type horizon");
  if (nval != 1 && nval != 3 && nval != 7)
    error->all(FLERR,
               "pair_coeff peri/unsat: got {} values after the types; expected 'K G delta', "
               "'K G delta sa n S1 S2' or, for two different types, 'delta'",
               nval);

  double K = 0.0, G = 0.0, delta, sa = -1.0, n = 2.0, s1 = 0.0, s2 = 1.0;
  if (nval == 1) {
    delta = utils::numeric(FLERR, arg[2], false, lmp);
    if (delta < 0.0)
      error->all(FLERR, "pair_coeff peri/unsat: cross-type horizon {} must be >= 0 (0 = no bonds)",
                 delta);
  } else {
    K = utils::numeric(FLERR, arg[2], false, lmp);
    G = utils::numeric(FLERR, arg[3], false, lmp);
    delta = utils::numeric(FLERR, arg[4], false, lmp);
    if (nval == 7) {
      sa = utils::numeric(FLERR, arg[5], false, lmp);
      n = utils::numeric(FLERR, arg[6], false, lmp);
      s1 = utils::numeric(FLERR, arg[7], false, lmp);
      s2 = utils::numeric(FLERR, arg[8], false, lmp);
    } else {
      // paper default sa = 20 kPa, expressed in the pressure unit of the unit style
      const std::string us = update->unit_style;
      if (us == "si") sa = 20.0e3;
      else if (us == "micro") sa = 20.0;    // pressure unit 1 kPa
      else if (us == "nano") sa = 0.02;     // pressure unit 1 MPa
      else if (us == "cgs") sa = 2.0e5;     // pressure unit 0.1 Pa
      else
        error->all(FLERR,
                   "pair_coeff peri/unsat: no default air-entry suction under units {}; give "
                   "all of K G delta sa n S1 S2",
                   us);
    }
    if (!(K > 0.0))
      error->all(FLERR, "pair_coeff peri/unsat: bulk modulus K = {} must be positive", K);
    if (!(G >= 0.0))
      error->all(FLERR, "pair_coeff peri/unsat: shear modulus G = {} must be >= 0", G);
    if (!(delta > 0.0))
      error->all(FLERR, "pair_coeff peri/unsat: horizon delta = {} must be positive", delta);
    if (!(sa > 0.0))
      error->all(FLERR, "pair_coeff peri/unsat: air-entry suction sa = {} must be positive", sa);
    if (!(n > 1.0))
      error->all(FLERR, "pair_coeff peri/unsat: van Genuchten n = {} must be greater than 1", n);
    if (!(s1 >= 0.0 && s1 <= 1.0) || !(s2 >= 0.0 && s2 <= 1.0))
      error->all(FLERR,
                 "pair_coeff peri/unsat: saturations S1 = {} and S2 = {} must lie in [0, 1]", s1,
                 s2);
    if (s2 < s1)
      error->all(FLERR, "pair_coeff peri/unsat: S2 = {} must not be smaller than S1 = {}", s2, s1);
  }

  int count = 0;
  for (int i = ilo; i <= ihi; i++) {
    for (int j = MAX(jlo, i); j <= jhi; j++) {
      if (i == j) {
        if (nval == 1) {
          if (ilo == ihi && jlo == jhi)
            error->all(FLERR,
                       "pair_coeff peri/unsat: type {} needs its material: pair_coeff {} {} K G "
                       "delta [sa n S1 S2]",
                       i, i, i);
          continue;    // wildcard cross-horizon line: leave the materials alone
        }
        bulk[i] = K;
        shear[i] = G;
        vg_sa[i] = sa;
        vg_n[i] = n;
        vg_s1[i] = s1;
        vg_s2[i] = s2;
        shrink_law[i] = law;
        shrink_kappa[i] = kappa;
        shrink_e0[i] = e0;
        shrink_pat[i] = pat;
        stiff_law[i] = slaw;
        stiff_alpha[i] = alpha;
        stiff_beta[i] = beta;
        stiff_pref[i] = pref;
      }
      cut[i][j] = delta;
      setflag[i][j] = 1;
      count++;
    }
  }
  if (count == 0)
    error->all(FLERR, "pair_coeff peri/unsat: no type pair matched {} {}", arg[0], arg[1]);

  // the per-atom suction exists from the first pair_coeff on, so a dump or a
  // variable may name f_PERI_UNSAT_SUCTION before the first run
  fix_suction = dynamic_cast<FixPeriUnsatSuction *>(internal_fix(FIX_SUCTION_ID, "suction"));
  suction_created = 1;
}

/* ---------------------------------------------------------------------- */

double PairPeriUnsat::init_one(int i, int j)
{
  for (int t : {i, j})
    if (!setflag[t][t])
      error->all(FLERR,
                 "pair_style peri/unsat: material of type {} is not set; add pair_coeff {} {} K "
                 "G delta [sa n S1 S2]",
                 t, t, t);
  // unset cross horizon: the smaller of the two horizons, so that the bond
  // lies inside the horizon of both points
  if (i != j && !setflag[i][j]) cut[i][j] = MIN(cut[i][i], cut[j][j]);
  cut[j][i] = cut[i][j];
  if (contact_on) return MAX(cut[i][j], 2.0 * r_sh);
  return cut[i][j];
}

/* ---------------------------------------------------------------------- */

/* ----------------------------------------------------------------------
   frozen TYPES: resolve the types, and refuse a frozen point that is not at
   its reference position (its bonds to other frozen points are never
   computed, which is exact only while they do not stretch)
------------------------------------------------------------------------- */

void PairPeriUnsat::check_frozen()
{
  if (!allocated) return;
  for (int t = 0; t <= atom->ntypes; t++) frozen[t] = 0;
  if (frozen_spec.empty()) return;
  int lo, hi;
  utils::bounds(FLERR, frozen_spec, 1, atom->ntypes, lo, hi, error);
  for (int t = lo; t <= hi; t++) frozen[t] = 1;
  double dmax = 0.0;
  for (int a = 1; a <= atom->ntypes; a++)
    for (int b = 1; b <= atom->ntypes; b++) dmax = MAX(dmax, cut[a][b]);
  const double tol = 1e-9 * dmax;
  double **x = atom->x, **x0 = atom->x0;
  const int periodic = domain->xperiodic || domain->yperiodic || domain->zperiodic;
  tagint mine = MAXTAGINT, first;
  double moved = 0.0;
  for (int i = 0; i < atom->nlocal; i++) {
    if (!frozen[atom->type[i]]) continue;
    double d[3] = {x[i][0] - x0[i][0], x[i][1] - x0[i][1], x[i][2] - x0[i][2]};
    if (periodic) domain->minimum_image(FLERR, d);
    const double r = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (r > tol && atom->tag[i] < mine) {
      mine = atom->tag[i];
      moved = r;
    }
  }
  MPI_Allreduce(&mine, &first, 1, MPI_LMP_TAGINT, MPI_MIN, world);
  if (first == MAXTAGINT) return;
  double info = (mine == first) ? moved : 0.0, all;
  MPI_Allreduce(&info, &all, 1, MPI_DOUBLE, MPI_SUM, world);
  error->all(FLERR,
             "pair_style peri/unsat: atom {} of a frozen type ({}) is {:.4g} from its reference "
             "position; frozen points must stay where they are (hold them with fix setforce 0 0 "
             "0 and zero velocity), or leave their types out of 'frozen'",
             first, frozen_spec, all);
}

void PairPeriUnsat::init_style()
{
  sig_valid = 0;
  if (!atom->peri_flag || !atom->vfrac_flag || !atom->x0)
    error->all(FLERR,
               "pair_style peri/unsat requires atom_style peri (volume vfrac and reference "
               "position x0); the current atom style is {}",
               atom->atom_style);
  if (atom->map_style == Atom::MAP_NONE)
    error->all(FLERR,
               "pair_style peri/unsat requires an atom map; add 'atom_modify map array' before "
               "the box is created");
  if (domain->dimension != 3)
    error->all(FLERR, "pair_style peri/unsat is a 3d model; use 'dimension 3'");
  check_frozen();

  if (lc_from_lattice) {
    const Lattice *lat = domain->lattice;
    if (!lat || lat->style == Lattice::NONE)
      error->all(FLERR, "pair_style peri/unsat: 'partial lattice' needs a lattice command");
    if (lat->xlattice != lat->ylattice || lat->xlattice != lat->zlattice)
      error->all(FLERR,
                 "pair_style peri/unsat: 'partial lattice' needs equal lattice spacings, got {} "
                 "{} {}",
                 lat->xlattice, lat->ylattice, lat->zlattice);
    lc_partial = lat->xlattice;
  }

  if (!modify->get_fix_by_id(FIX_BONDS_ID) && families_built)
    error->all(FLERR,
               "pair_style peri/unsat: its internal fix {} was deleted (unfix) after the bond "
               "families were built; the families and every broken bond went with it. Do not "
               "unfix {}; to start again from intact bonds, give 'pair_style none' and define "
               "peri/unsat anew",
               FIX_BONDS_ID, FIX_BONDS_ID);
  if (!modify->get_fix_by_id(FIX_SUCTION_ID) && suction_created)
    error->all(FLERR,
               "pair_style peri/unsat: its internal fix {} was deleted (unfix); the suction of "
               "every atom went with it (a flow or ramp would restart from 0). Do not unfix {}",
               FIX_SUCTION_ID, FIX_SUCTION_ID);
  fix_bonds = dynamic_cast<FixPeriUnsatBonds *>(internal_fix(FIX_BONDS_ID, "bond"));
  fix_suction = dynamic_cast<FixPeriUnsatSuction *>(internal_fix(FIX_SUCTION_ID, "suction"));
  cache_nlocal = -1;

  // contact needs the pairs that are not (or no longer) bonded: a half list
  if (contact_on) neighbor->add_request(this);
}

/* ---------------------------------------------------------------------- */

void PairPeriUnsat::write_restart_settings(FILE *fp)
{
  fwrite(&influence_kind, sizeof(int), 1, fp);
  fwrite(&lc_partial, sizeof(double), 1, fp);
  fwrite(&lc_from_lattice, sizeof(int), 1, fp);
  fwrite(&contact_on, sizeof(int), 1, fp);
  fwrite(&c_sh, sizeof(double), 1, fp);
  fwrite(&r_sh, sizeof(double), 1, fp);
  const int nfrozen = frozen_spec.size();
  fwrite(&nfrozen, sizeof(int), 1, fp);
  if (nfrozen) fwrite(frozen_spec.data(), sizeof(char), nfrozen, fp);
}

void PairPeriUnsat::read_restart_settings(FILE *fp)
{
  if (comm->me == 0) {
    utils::sfread(FLERR, &influence_kind, sizeof(int), 1, fp, nullptr, error);
    utils::sfread(FLERR, &lc_partial, sizeof(double), 1, fp, nullptr, error);
    utils::sfread(FLERR, &lc_from_lattice, sizeof(int), 1, fp, nullptr, error);
    utils::sfread(FLERR, &contact_on, sizeof(int), 1, fp, nullptr, error);
    utils::sfread(FLERR, &c_sh, sizeof(double), 1, fp, nullptr, error);
    utils::sfread(FLERR, &r_sh, sizeof(double), 1, fp, nullptr, error);
  }
  MPI_Bcast(&influence_kind, 1, MPI_INT, 0, world);
  MPI_Bcast(&lc_partial, 1, MPI_DOUBLE, 0, world);
  MPI_Bcast(&lc_from_lattice, 1, MPI_INT, 0, world);
  MPI_Bcast(&contact_on, 1, MPI_INT, 0, world);
  MPI_Bcast(&c_sh, 1, MPI_DOUBLE, 0, world);
  MPI_Bcast(&r_sh, 1, MPI_DOUBLE, 0, world);
  int nfrozen = 0;
  if (comm->me == 0) utils::sfread(FLERR, &nfrozen, sizeof(int), 1, fp, nullptr, error);
  MPI_Bcast(&nfrozen, 1, MPI_INT, 0, world);
  std::string spec(nfrozen, ' ');
  if (nfrozen && comm->me == 0)
    utils::sfread(FLERR, spec.data(), sizeof(char), nfrozen, fp, nullptr, error);
  if (nfrozen) MPI_Bcast(spec.data(), nfrozen, MPI_CHAR, 0, world);
  frozen_spec = spec;
}

void PairPeriUnsat::write_restart(FILE *fp)
{
  write_restart_settings(fp);
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = i; j <= atom->ntypes; j++) {
      fwrite(&setflag[i][j], sizeof(int), 1, fp);
      if (!setflag[i][j]) continue;
      fwrite(&cut[i][j], sizeof(double), 1, fp);
      if (i == j) {
        double v[NRESTART] = {bulk[i], shear[i], vg_sa[i], vg_n[i], vg_s1[i], vg_s2[i],
                              (double) shrink_law[i], shrink_kappa[i], shrink_e0[i],
                              shrink_pat[i], (double) stiff_law[i], stiff_alpha[i],
                              stiff_beta[i], stiff_pref[i]};
        fwrite(v, sizeof(double), NRESTART, fp);
      }
    }
}

void PairPeriUnsat::read_restart(FILE *fp)
{
  read_restart_settings(fp);
  allocate();
  const int me = comm->me;
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = i; j <= atom->ntypes; j++) {
      if (me == 0) utils::sfread(FLERR, &setflag[i][j], sizeof(int), 1, fp, nullptr, error);
      MPI_Bcast(&setflag[i][j], 1, MPI_INT, 0, world);
      if (!setflag[i][j]) continue;
      if (me == 0) utils::sfread(FLERR, &cut[i][j], sizeof(double), 1, fp, nullptr, error);
      MPI_Bcast(&cut[i][j], 1, MPI_DOUBLE, 0, world);
      if (i == j) {
        double v[NRESTART];
        if (me == 0) utils::sfread(FLERR, v, sizeof(double), NRESTART, fp, nullptr, error);
        MPI_Bcast(v, NRESTART, MPI_DOUBLE, 0, world);
        bulk[i] = v[0];
        shear[i] = v[1];
        vg_sa[i] = v[2];
        vg_n[i] = v[3];
        vg_s1[i] = v[4];
        vg_s2[i] = v[5];
        shrink_law[i] = (int) v[6];
        shrink_kappa[i] = v[7];
        shrink_e0[i] = v[8];
        shrink_pat[i] = v[9];
        stiff_law[i] = (int) v[10];
        stiff_alpha[i] = v[11];
        stiff_beta[i] = v[12];
        stiff_pref[i] = v[13];
      }
    }
}

/* ---------------------------------------------------------------------- */

int PairPeriUnsat::pack_forward_comm(int n, int *list, double *buf, int /*pbc_flag*/,
                                     int * /*pbc*/)
{
  int m = 0;
  if (comm_mode == COMM_STIFF) {
    for (int k = 0; k < n; k++) buf[m++] = gstiff[list[k]];
    return m;
  }
  if (comm_mode == COMM_ROWS) {
    for (int k = 0; k < n; k++) buf[m++] = bchanged[list[k]];
    return m;
  }
  if (comm_mode == COMM_STIFF2) {
    for (int k = 0; k < n; k++) {
      buf[m++] = gstiff[list[k]];
      buf[m++] = gstiff[nmax_stiff + list[k]];
    }
    return m;
  }
  for (int k = 0; k < n; k++) {
    const int j = list[k];
    buf[m++] = coefA[j];
    buf[m++] = coefB[j];
    buf[m++] = coefP[j];
    buf[m++] = coefF[j];
    buf[m++] = coefS[j];
  }
  return m;
}

void PairPeriUnsat::unpack_forward_comm(int n, int first, double *buf)
{
  int m = 0;
  const int last = first + n;
  if (comm_mode == COMM_STIFF) {
    for (int i = first; i < last; i++) gstiff[i] = buf[m++];
    return;
  }
  if (comm_mode == COMM_ROWS) {
    for (int i = first; i < last; i++) bchanged[i] = buf[m++];
    return;
  }
  if (comm_mode == COMM_STIFF2) {
    for (int i = first; i < last; i++) {
      gstiff[i] = buf[m++];
      gstiff[nmax_stiff + i] = buf[m++];
    }
    return;
  }
  for (int i = first; i < last; i++) {
    coefA[i] = buf[m++];
    coefB[i] = buf[m++];
    coefP[i] = buf[m++];
    coefF[i] = buf[m++];
    coefS[i] = buf[m++];
  }
}

int PairPeriUnsat::pack_reverse_comm(int n, int first, double *buf)
{
  int m = 0;
  if (comm_mode == COMM_BLOCK) {
    for (int i = first; i < first + n; i++)
      for (int c = 0; c < 6; c++) buf[m++] = cblock[6 * (size_t) i + c];
    return m;
  }
  for (int i = first; i < first + n; i++) buf[m++] = kstiff[i];
  return m;
}

void PairPeriUnsat::unpack_reverse_comm(int n, int *list, double *buf)
{
  if (comm_mode == COMM_BLOCK) {
    for (int k = 0, m = 0; k < n; k++)
      for (int c = 0; c < 6; c++) cblock[6 * (size_t) list[k] + c] += buf[m++];
    return;
  }
  for (int k = 0; k < n; k++) kstiff[list[k]] += buf[k];
}

/* ----------------------------------------------------------------------
   upper bound on the stiffness row sums at the current state (block
   Gershgorin).  Linearising the bond force nu V_i V_j (t_ij + t_ji) n_ij:
     pairwise: omega nu V_i V_j (B_i + B_j) along n plus |T|/r across it,
               on the diagonal block and on block ij alike;
     dilatation: A_i = a_i theta_i + ..., a_i = dA_i/dtheta_i, couples u_i to
               every u_k of its family through theta_i, and so row i to the
               families of its partners: 2 omega nu V_i V_j r0 g_j per bond
               plus 2 |S_i| g_i, with g_i = |a_i| (3/m_i) sum omega nu r0 V_k
               and S_i = sum_j omega nu V_i V_j r0 n_ij;
     contact:  c_sh V_i V_j (1/d + max(0, 1/r - 1/d)) for every unbonded pair
               within 1.1 d (so a pair closing in between two updates counts);
               in the blocks 2 c_sh V_i V_j / d along the pair, the rest across.
   Each term is counted on both ends.  See doc/peri_unsat_relax.md.
------------------------------------------------------------------------- */

void PairPeriUnsat::grow_stiff()
{
  if (atom->nmax <= nmax_stiff) return;
  nmax_stiff = atom->nmax;
  memory->destroy(gstiff);
  memory->destroy(kstiff);
  memory->destroy(sstiff);
  memory->create(gstiff, 2 * nmax_stiff, "peri/unsat:gstiff");
  memory->create(kstiff, nmax_stiff, "peri/unsat:kstiff");
  memory->create(sstiff, 3 * nmax_stiff, "peri/unsat:sstiff");
}

// the start of the bound's passes: each row's sums of the first hold its
// frozen bonds' share, the row bounds of the second nothing yet
void PairPeriUnsat::bound_start()
{
  grow_stiff();
  for (int i = 0; i < atom->nlocal; i++) gstiff[i] = gfrozen[i];
  for (int i = 0; i < 3 * atom->nlocal; i++) sstiff[i] = 0.0;
  for (int i = 0; i < atom->nlocal + atom->nghost; i++) kstiff[i] = 0.0;
}

// the row bound's g_i = |a_i| (3/m_i) sum, and with blocks g_i (1 + rho_i)
// in the second half of gstiff with the S_i term of each block
// (stiffness_blocks_start); needs the coefficients of the state
void PairPeriUnsat::bound_scale(double *blocks)
{
  const int *type = atom->type;
  const double *vfrac = atom->vfrac;
  const double *wvolume = fix_bonds->wvolume;
  double *gblock = gstiff + nmax_stiff;
  for (int i = 0; i < atom->nlocal; i++) {
    const double hsum = gstiff[i] * vfrac[i];
    const double m = wvolume[i], K = bulk[type[i]] * coefF[i], G = shear[type[i]] * coefF[i];
    const double a = (3.0 * K - 5.0 * G * (2.0 * m - mintact[i]) / m) / m;
    gstiff[i] *= std::fabs(a) * 3.0 / m;
    if (blocks) gblock[i] = stiffness_blocks_start(blocks + 6 * i, i, hsum, gstiff[i]);
  }
}

// between the two passes (bound_fusing: the kind): the factors, and the
// blocks' S terms in bstiff; both factors go to the ghosts at once
void PairPeriUnsat::bound_factors()
{
  const bool blocks = bound_fusing == 2;
  if (blocks) bstiff.resize(6 * (size_t) atom->nlocal);
  bound_scale(blocks ? bstiff.data() : nullptr);
  comm_mode = blocks ? COMM_STIFF2 : COMM_STIFF;
  comm->forward_comm(this, blocks ? 2 : 1);
  comm_mode = COMM_COEF;
}

// after the second pass: the S_i term of the row bound, 2 |S_i| g_i; the
// passes are done (their kind is bound_kind)
void PairPeriUnsat::bound_finish()
{
  for (int i = 0; i < atom->nlocal; i++) {
    const double *S = sstiff + 3 * i;
    kstiff[i] += 2.0 * std::sqrt(S[0] * S[0] + S[1] * S[1] + S[2] * S[2]) * gstiff[i];
  }
  bound_kind = bound_fusing;
  bound_fusing = 0;
  bound_rows_only = false;
}

// the bound after breaks may keep the base's rows: one of this kind, made
// for this cache (build_cache clears it) and these coefficients, on every
// rank.  Collective
bool PairPeriUnsat::bound_rows_possible(int kind) const
{
  const size_t nlocal = atom->nlocal;
  int ok = base_kind == kind && base_coef == coef_version && kbase.size() == nlocal &&
      (kind == 1 || bbase.size() == 6 * nlocal) && fam_changed.size() == nlocal;
  int all = 0;
  MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, world);
  return all != 0;
}

// the rows computed anew after breaks: a point that lost a bond since the
// base, and every point bonded to one (its dilatation coupling and its
// bonds' forces changed; a ghost's loss comes from its owner).  Collective
void PairPeriUnsat::bound_select_rows()
{
  const int nlocal = atom->nlocal, nall = nlocal + atom->nghost;
  bchanged.assign(nall, 0.0);
  for (int i = 0; i < nlocal; i++) bchanged[i] = fam_changed[i];
  comm_mode = COMM_ROWS;
  comm->forward_comm(this, 1);
  comm_mode = COMM_COEF;
  std::vector<char> listed(nlocal, 0);
  rowlist.clear();
  auto add = [&](int a) {
    if (a < nlocal && !listed[a]) {
      listed[a] = 1;
      rowlist.push_back(a);
    }
  };
  for (int a = 0; a < nall; a++) {
    if (bchanged[a] == 0.0) continue;
    add(a);
    if (a < nlocal)
      for (int b = bstart[a]; b < bstart[a + 1]; b++) add(bj[b]);
    for (int t = tstart[a]; t < tstart[a + 1]; t++) add(towner[t]);
  }
  bound_rows_renewed += (bigint) rowlist.size();
  bound_rows_offered += nlocal;
}

// the bound's second pass for the rows of rowlist, each row by itself: the
// terms of force_loop's pass, added in its order (the entries held by other
// atoms, by owner, then the row's own), so the same numbers to the last bit
void PairPeriUnsat::bound_rows_pass()
{
  const double *vfrac = atom->vfrac;
  const double *xx = atom->x[0];
  const double *gs = gstiff, *gb = gstiff + nmax_stiff;
  const bool with_blocks = bound_fusing == 2;
  for (const int i : rowlist) {
    double ki = kstiff[i], bi[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    if (with_blocks)
      for (int c = 0; c < 6; c++) bi[c] = bstiff[6 * i + c];
    double *bp = with_blocks ? bi : nullptr;
    // entry b held by atom o with partner j: the bound's terms of force_loop
    auto entry = [&](int o, int b, double gso, double gbo) {
      const int j = bj[b];
      const double wVV = bwv[b] * vfrac[o] * vfrac[j];
      const double T = bond_force(wVV, br0[b], be[b], coefA[o] + coefA[j], coefB[o] + coefB[j]);
      const double ri = brinv[b];
      const double ka = wVV * (coefB[o] + coefB[j]), g = std::fabs(T) * ri, wr = wVV * br0[b];
      const double u[3] = {(xx[3 * j] - xx[3 * o]) * ri, (xx[3 * j + 1] - xx[3 * o + 1]) * ri,
                           (xx[3 * j + 2] - xx[3 * o + 2]) * ri};
      bound_add(ki, bp, ka, g, wr, gso, gbo, u);
    };
    for (int t = tstart[i]; t < tstart[i + 1]; t++) {
      const int o = towner[t];
      entry(o, tentry[t], gs[o], with_blocks ? gb[o] : 0.0);
    }
    for (int b = bstart[i]; b < bstart[i + 1]; b++)
      entry(i, b, gs[bj[b]], with_blocks ? gb[bj[b]] : 0.0);
    kstiff[i] = ki;
    if (with_blocks)
      for (int c = 0; c < 6; c++) bstiff[6 * i + c] = bi[c];
  }
}

// the masses' base from the bound just made (kstiff without contact,
// bstiff; bound_kind): taken whole, or only its rows of rowlist, after which
// kstiff and bstiff hold the base (the other rows as they were)
void PairPeriUnsat::bound_commit(bool rows_only)
{
  const int nlocal = atom->nlocal;
  const bool blocks = bound_kind == 2;
  if (rows_only) {
    for (const int i : rowlist) {
      kbase[i] = kstiff[i];
      if (blocks)
        for (int c = 0; c < 6; c++) bbase[6 * i + c] = bstiff[6 * i + c];
    }
    std::copy(kbase.begin(), kbase.end(), kstiff);
    if (blocks) std::copy(bbase.begin(), bbase.end(), bstiff.begin());
  } else {
    kbase.assign(kstiff, kstiff + nlocal);
    if (blocks) bbase.assign(bstiff.begin(), bstiff.begin() + 6 * (size_t) nlocal);
    else bbase.clear();
  }
  base_kind = bound_kind;
  base_coef = coef_version;
  fam_changed.assign(nlocal, 0);
}

void PairPeriUnsat::stiffness_bound(double *kout, double *blocks, bool record)
{
  const int nlocal = atom->nlocal, nall = nlocal + atom->nghost;
  const double *vfrac = atom->vfrac;
  grow_stiff();
  const int kind = blocks ? 2 : 1;
  if (bound_eval != neval || bound_kind != kind) {
    // the bonds' part in the loops of a force evaluation that takes it along
    // (request_bound), their dilatation and forces into scratch; at the
    // state's positions they give its extensions and 1/r again, bit for bit.
    // The masses after breaks that no evaluation took along (threads) keep
    // the base's other rows here, as that evaluation would have
    const bool rows_only = record && bound_request == kind && bound_rows_possible(kind);
    bound_fusing = kind;
    bound_start();
    std::vector<double> th(nlocal, 0.0);
    theta_range_bound(0, nlocal, th.data());
    bound_factors();
    if (rows_only) {
      bound_select_rows();
      bound_rows_pass();
    } else {
      std::vector<double> fo(3 * (size_t) nlocal, 0.0);
      force_range_bound(0, nlocal, fo.data());
    }
    bound_finish();
    if (record) {
      bound_commit(rows_only);
      bound_request = 0;
    }
  }
  if (blocks)
    for (int i = 0; i < 6 * nlocal; i++) blocks[i] = bstiff[i];
  bound_eval = -1;
  if (blocks && contact_on) cblock.assign(6 * (size_t) nall, 0.0);

  if (contact_on) {
    double **x = atom->x;
    const int newton_pair = force->newton_pair;
    const std::vector<int> &unbonded = contact_unbonded();
    const int ncand = static_cast<int>(cpair.size() / 2);
    // the blocks count a pair once it is in contact, and go on counting it while
    // it stays within 1.1 d (a pair at the edge of contact would otherwise make
    // the masses anew every time it touches again), until the candidates are
    // made anew
    const bool was_valid = ccounted_version == cpair_version;
    std::vector<char> counted(ncand, 0);
    for (const int c : unbonded) {
      {
        const int i = cpair[2 * c], j = cpair[2 * c + 1];
        const double dx = x[i][0] - x[j][0], dy = x[i][1] - x[j][1], dz = x[i][2] - x[j][2];
        const double rsq = dx * dx + dy * dy + dz * dz;
        const double d = cdist[c];
        if (!(d > 0.0) || rsq >= 1.21 * d * d) continue;
        counted[c] = !blocks || rsq < d * d || (was_valid && ccounted[c]);
        const double r = std::sqrt(rsq);
        const double kc = 2.0 * c_sh * vfrac[i] * vfrac[j] *
            (1.0 / d + ((r > 0.0) ? MAX(0.0, 1.0 / r - 1.0 / d) : 1.0e3 / d));
        kstiff[i] += kc;
        if (newton_pair || j < nlocal) kstiff[j] += kc;
        if (blocks && counted[c]) {
          // a pair that is or was in contact as a spring, 2 |A| at both ends:
          // 2 c V V / d along n, 2 |F| / r across it (isotropic where r = 0).
          // A pair never in contact has no stiffness; one that engages later
          // is counted by contacts_outside_bound() (the row bound counts every
          // pair within 1.1 d instead)
          const double ka = 2.0 * c_sh * vfrac[i] * vfrac[j] / d;
          const double g = (r > 0.0) ? kc - ka : kc;
          const double del[3] = {dx, dy, dz};
          const double kd = (r > 0.0) ? (ka - g) / rsq : 0.0;
          for (int e = 0; e < ((newton_pair || j < nlocal) ? 2 : 1); e++)
            PeriUnsat::sym6_add(cblock.data() + 6 * ((e == 0) ? i : j), kd, del, g);
        }
      }
    }
    if (newton_pair) {
      comm->reverse_comm(this, 1);
      if (blocks) {
        comm_mode = COMM_BLOCK;
        comm->reverse_comm(this, 6);
        comm_mode = COMM_COEF;
      }
    }
    if (blocks)
      for (int i = 0; i < 6 * nlocal; i++) blocks[i] += cblock[i];
    if (record) {
      ccounted.swap(counted);
      ccounted_version = cpair_version;
      ncontact_outside = 0;
    }
  }
  for (int i = 0; i < nlocal; i++) kout[i] = kstiff[i];
}

/* ----------------------------------------------------------------------
   the block-diagonal bound without contact (stiffness_bound's blocks).  The
   stiffness is the bonds' spring blocks plus, per family i, the rank-one
   term alpha_i g_i g_i^T of its dilatation (g_i = d theta_i / dx, with the
   block gamma_ij n_ij at each partner j and -S_i at i, S_i = sum_j gamma_ij
   n_ij).  By Cauchy-Schwarz with the weights |g_i|'s blocks,
     (g_i . x)^2 <= (Gamma_i + |S_i|) (sum_j gamma_ij (n_ij . x_j)^2
                                       + |S_i| (s_i . x_i)^2),
   Gamma_i = sum_j gamma_ij, s_i = S_i / |S_i|: the row bound takes 2 Gamma_i
   for Gamma_i + |S_i| and I for the projectors n n^T, s s^T.  Here the start
   of block i (set to its S_i term) from the row bound's g_i (|alpha_i|
   Gamma_i in its units) and S_i (sstiff) and hsum = V_i sum_j omega nu r0 V_j,
   the scale of |S_i| (the triangle inequality bounds their ratio by 1);
   returns g_i (1 + |S_i| / Gamma_i), which the bonds' pass of stiffness_bound
   takes along each bond
------------------------------------------------------------------------- */

double PairPeriUnsat::stiffness_blocks_start(double *block, int i, double hsum, double g) const
{
  const double *S = sstiff + 3 * i;
  const double sn = std::sqrt(S[0] * S[0] + S[1] * S[1] + S[2] * S[2]);
  // frozen-frozen bonds are not in sstiff: there only the bound 1 holds
  const double rho = (gfrozen[i] > 0.0 || !(hsum > 0.0)) ? 1.0 : MIN(1.0, sn / hsum);
  for (int c = 0; c < 6; c++) block[c] = 0.0;
  if (sn > 0.0) PeriUnsat::sym6_add(block, (1.0 + rho) * g / sn, S, 0.0);
  return g * (1.0 + rho);
}

/* ---------------------------------------------------------------------- */

void *PairPeriUnsat::extract(const char *str, int &dim)
{
  dim = 2;
  if (strcmp(str, "delta") == 0) return (void *) cut;
  dim = 1;
  if (strcmp(str, "bulk") == 0) return (void *) bulk;
  if (strcmp(str, "shear") == 0) return (void *) shear;
  return nullptr;
}

void *PairPeriUnsat::extract_peratom(const char *str, int &ncol)
{
  ncol = 0;
  if (strcmp(str, "theta") == 0) return (void *) theta;
  if (strcmp(str, "damage") == 0) return (void *) damage;
  return nullptr;
}

/* ---------------------------------------------------------------------- */

double PairPeriUnsat::memory_usage()
{
  double bytes = Pair::memory_usage();
  bytes += 7.0 * nmax * sizeof(double);
  bytes += (double) maxcache * (2 * sizeof(int) + 4 * sizeof(double));
  bytes += (double) maxstart * sizeof(int);
  return bytes;
}

/* ----------------------------------------------------------------------
   the pair's internal fix `id` (style = id): found, or created now; a user
   fix with that ID is refused
------------------------------------------------------------------------- */

Fix *PairPeriUnsat::internal_fix(const char *fid, const char *what)
{
  Fix *found = modify->get_fix_by_id(fid);
  if (found && strcmp(found->style, fid) != 0)
    error->all(FLERR,
               "pair_style peri/unsat: fix ID {} is reserved for the pair's internal {} fix; "
               "rename your fix {} (style {})",
               fid, what, found->id, found->style);
  if (!found) {
    creating_fix = 1;
    found = modify->add_fix(fmt::format("{} all {}", fid, fid));
    creating_fix = 0;
  }
  if (!found) error->all(FLERR, "pair_style peri/unsat: could not create its {} fix", what);
  return found;
}
