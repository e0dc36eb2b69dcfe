/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: pair_style peri/unsat
   Linear peridynamic solid (LPS, Silling et al. 2007) whose isotropic force
   term carries the suction stress S_r(s) s of unsaturated soil (Bishop's
   effective stress with chi = S_r).  Forces are true forces in newtons and
   are exactly -dE/dy of the energy E = sum_i V_i W_i (see doc/pair_peri_unsat.md).
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_PAIR_H
#define PERI_UNSAT_PAIR_H

#include "atom.h"
#include "pair.h"

#include <array>
#include <vector>

#include <string>

namespace LAMMPS_NS {

class PairPeriUnsat : public Pair {
 public:
  PairPeriUnsat(class LAMMPS *);
  ~PairPeriUnsat() override;
  void compute(int, int) override;
  void settings(int, char **) override;
  void coeff(int, char **) override;
  void init_style() override;
  double init_one(int, int) override;
  void write_restart(FILE *) override;
  void read_restart(FILE *) override;
  void write_restart_settings(FILE *) override;
  void read_restart_settings(FILE *) override;
  int pack_forward_comm(int, int *, double *, int, int *) override;
  void unpack_forward_comm(int, int, double *) override;
  void *extract(const char *, int &) override;
  void *extract_peratom(const char *, int &) override;
  double memory_usage() override;

  // per-type material (index by type; set by pair_coeff I I ...)
  double *bulk;     // bulk modulus K (Pa)
  double *shear;    // shear modulus G (Pa)
  double *vg_sa;    // van Genuchten air-entry suction sa (Pa)
  double *vg_n;     // van Genuchten n (> 1)
  double *vg_s1;    // residual degree of saturation S1
  double *vg_s2;    // maximum degree of saturation S2
  // shrinkage law per type (pair_coeff ... shrink bbm kappa_s e0 p_at): 0 the
  // paper's (isotropic stress S_r s), 1 the Barcelona Basic Model's elastic
  // suction strain eps_v = -kappa_s / (1 + e0) ln((s + p_at) / p_at)
  int *shrink_law;
  double *shrink_kappa, *shrink_e0, *shrink_pat;
  // stiffness law per type (pair_coeff ... stiff oh alpha beta p_ref): K and G
  // times f(s) = 1 + alpha (s / p_ref) S_e(s)^beta (Oh, Vanapalli and Puppala
  // 2009), S_e the van Genuchten effective saturation; 0 = constant (f = 1)
  int *stiff_law;
  double *stiff_alpha, *stiff_beta, *stiff_pref;
  double **cut;     // horizon delta of bonds between types I and J (m); 0 = no bonds

  int influence_kind;    // PeriUnsat::Influence
  double lc_partial;     // lattice spacing for the partial-volume rule (m); 0 = off
  int lc_from_lattice;   // 1: take lc_partial from the current lattice at init

  std::string frozen_spec;   // types held in place (pair_style keyword frozen), "" = none
  int *frozen;              // per type: 1 if frozen (resolved from frozen_spec at init)
  double *mfrozen;          // per local atom: sum omega V_j r0^2 over its frozen-frozen bonds
  double *gfrozen;          // per local atom: sum omega r0 V_j over them (stiffness bound)

  int contact_on;         // 1: short-range contact between unbonded points
  double c_sh, r_sh;      // contact constant (force/volume^2) and radius (length)

  class FixPeriUnsatBonds *fix_bonds;       // bond state (internal fix PERI_UNSAT_BONDS)
  class FixPeriUnsatSuction *fix_suction;   // per-atom suction (internal fix PERI_UNSAT_SUCTION)
  static constexpr const char *FIX_BONDS_ID = "PERI_UNSAT_BONDS";
  static constexpr const char *FIX_SUCTION_ID = "PERI_UNSAT_SUCTION";
  int families_built;     // 1 once its bond families existed (unfix of the fix is then refused)
  int suction_created;    // 1 once its suction fix exists (unfix of it is then refused)
  int creating_fix;       // 1 while the pair itself creates one of its internal fixes
  bigint neval;           // number of force evaluations so far (compute() calls)
  // how often the bond cache was built from the families: it is built at
  // every neighbour build (and whenever the break log does not describe the
  // current indices), so what another style keeps by atom index is valid
  // while this count stays.  LAMMPS' neighbor->ncalls is no such key: it
  // starts again from 0 at every run's set-up, whose build may re-sort atoms
  bigint cache_builds() const { return ncache_builds; }

  // recompute extensions, dilatations and the per-atom coefficients A, B, P of
  // the current positions (ghost positions must be current); no forces
  void compute_state();
  // only the bond cache and the family sums (intact volume, damage) of the
  // current bonds, as compute_state() makes them first; no state
  void sync_cache();
  // per-atom coefficients of the last compute_state(), local and ghost atoms
  const double *coef_A() const { return coefA; }
  const double *coef_B() const { return coefB; }
  const double *coef_P() const { return coefP; }
  const double *coef_F() const { return coefF; }    // stiffness factor f(s_i)
  const double *coef_S() const { return coefS; }    // suction stress S_r(s_i) s_i
  const double *intact_volume() const { return vintact; }    // local atoms

  // the bond force density t_ij + t_ji of a bond of reference length r0 and
  // extension e, with weight w (the influence, times V_i V_j for a force)
  // and the sums of its ends' coefficients A and B: the one expression of
  // the bond force, for the forces, the stiffness bound and the fracture fix
  static double bond_force(double w, double r0, double e, double Asum, double Bsum)
  {
    return w * (r0 * Asum + e * Bsum);
  }
  // the mechanical extension of that bond: e less the free shrinkage of its
  // ends (P = -S_r s / (3K) per atom)
  static double mechanical_extension(double r0, double e, double Psum)
  {
    return e + r0 * 0.5 * Psum;
  }

  // the intact bonds of the bond cache as springs along their current
  // direction: add(i, j, k, t, n) for every cached bond, i local, j local or
  // ghost (a local-local bond once, a local-ghost bond on its local side),
  // with k = omega nu V_i V_j (B_i + B_j), the slope of the bond's force with
  // its extension at fixed dilatation, t/r its force over its length (the
  // geometric stiffness across it; t > 0 in tension) and n the unit vector
  // from i to j.  Needs a compute_state() of the current positions.
  template <class Add> void bond_springs(Add add) const
  {
    const double *xx = atom->x[0];
    const double *vfrac = atom->vfrac;
    for (int i = 0; i < cache_nlocal; i++)
      for (int b = bstart[i]; b < bstart[i + 1]; b++) {
        const int j = bj[b];
        const double ri = brinv[b];
        const double n[3] = {(xx[3 * j] - xx[3 * i]) * ri, (xx[3 * j + 1] - xx[3 * i + 1]) * ri,
                             (xx[3 * j + 2] - xx[3 * i + 2]) * ri};
        const double wVV = bwv[b] * vfrac[i] * vfrac[j];
        add(i, j, wVV * (coefB[i] + coefB[j]),
            bond_force(wVV, br0[b], be[b], coefA[i] + coefA[j], coefB[i] + coefB[j]) * ri, n);
      }
  }

  double saturation(int itype, double s) const;    // S_r of type itype at suction s
  double suction_stress(int itype, double s) const;    // S_r(s) s, overflow-free
  // the isotropic stress the force carries at suction s: S_r(s) s (paper) or
  // -K eps_v(s) of the type's shrinkage law, so that free shrinkage is
  // theta = eps_v(s)
  double isotropic_stress(int itype, double s) const;
  enum { SHRINK_PAPER = 0, SHRINK_BBM = 1 };
  // the factor f(s) of the type's stiffness law (1 for a constant stiffness)
  double stiffness_factor(int itype, double s) const;
  enum { STIFF_CONSTANT = 0, STIFF_OH = 1 };
  static constexpr int NRESTART = 14;    // values per type in a restart file
  void check_frozen();    // resolve 'frozen' types; error if a frozen point moved

  // the peri/unsat pair style of this LAMMPS instance, or an error naming who
  // needs it and the current pair style (one message for every style)
  static PairPeriUnsat *require(class LAMMPS *lmp, const std::string &who);
  // the same, or nullptr: pair_style peri/unsat or its threaded variant peri/unsat/omp
  static PairPeriUnsat *find(class LAMMPS *lmp);

  // per local atom i, an upper bound k_i on the sum of the norms of the 3x3
  // blocks of row i of the stiffness matrix at the current state (needs a
  // compute_state() of the current positions).  By block Gershgorin every
  // eigenvalue of M^-1 K lies below max_i k_i / M_i.  With blocks (6 per
  // local atom: xx yy zz xy xz yz) also a block-diagonal bound K <= diag(D_i)
  // (D - K positive semi-definite): each bond's spring block A = k n n^T +
  // (T/r)(I - n n^T) enters the diagonal of both ends as 2 |A| (the 6x6 bond
  // matrix [A -A; -A A] lies below [2|A| 0; 0 2|A|]), the rest of the row
  // bound's dilatation coupling along the bonds and S_i (see
  // stiffness_blocks_start), each contact pair that is in contact, or was at an
  // earlier recording call and is still within 1.1 d, as a spring like a bond
  // (the row bound: every pair within 1.1 d).  record: this call's counted
  // pairs become those of contacts_outside_bound() (mode dynamic's masses);
  // without it nothing is kept (compute peri/unsat/atom).  Collective.
  void stiffness_bound(double *k, double *blocks = nullptr, bool record = false);
  // the bound after bonds broke (mode dynamic's masses after a check): ask
  // for the next force evaluation to take the bonds' part of stiffness_bound
  // (with blocks or not) along in its own two passes over the bonds (on one
  // thread; the same numbers as stiffness_bound computes at that state,
  // which then only adds the contact part).  Only the rows whose bonds or
  // partners' families changed since the last recording call are computed
  // at that state (a broken bond's ends and their families' points); every
  // other row keeps its bonds' part of that call (without threads, or with
  // them, in stiffness_bound's own passes).  cancel_bound() withdraws the
  // request
  void request_bound(int with_blocks) { bound_request = with_blocks + 1; }
  void cancel_bound() { bound_request = 0; }
  // the contact pairs that engaged (came within their contact distance) in
  // the force evaluations since the last stiffness_bound, which had not
  // counted them (the row bound counts the pairs within 1.1 of their contact
  // distance, the blocks only those in contact): the bound stays a bound
  // while this is 0 (mode dynamic makes its masses anew when it is not)
  bigint contacts_outside_bound() const { return ncontact_outside; }
  // rows of the bounds after breaks (request_bound) computed anew, and rows
  // they had (local atoms, summed over the requests)
  bigint bound_rows_renewed = 0, bound_rows_offered = 0;
  int pack_reverse_comm(int, int, double *) override;
  void unpack_reverse_comm(int, int *, double *) override;

  // per-atom results of the last compute() (local atoms)
  double *theta;     // dilatation theta_i
  double *damage;    // 1 - intact volume / reference volume

 protected:
  class Fix *internal_fix(const char *id, const char *what);   // find or create
  int nmax;            // allocated length of per-atom arrays
  double *coefA;       // per-atom A_i: t_ij = omega (r0 A_i + e B_i), forward-communicated
  double *coefB;       // per-atom B_i = 15 G_i / m_i
  double *coefP;       // per-atom sigma_i / (3 K_i): bond shift of free shrinkage
  double *coefF = nullptr;    // per-atom stiffness factor f(s_i) (K_i = f K, G_i = f G)
  double *coefS = nullptr;    // per-atom suction stress S_r(s_i) s_i (strength laws)
  double *mintact;     // sum omega r0^2 nu V_j over intact bonds
  double *vintact;     // sum V_j over intact bonds
  double *devsum;      // per-atom sum omega nu V_j (e^d)^2 (energy only)
  // per-atom isotropic stress sigv of the suction sigs and type sigt it was
  // computed for (sig_valid = 0: none is; set by init_style and coeff)
  double *sigs = nullptr, *sigv = nullptr;
  int *sigt = nullptr;
  int sig_valid = 0;
  int maxdev;

  // bond cache in CSR form over local atoms, rebuilt on reneighbor; local-local
  // bonds once (at the lower index), local-ghost bonds on the local side.  A bond
  // that breaks between rebuilds keeps its entry with weight 0 and slot -1
  // (refresh_cache): every sum over the cache then adds exact zeros for it
  int cache_nlocal;       // nlocal when the cache was built
  bigint ncache_builds = 0;    // build_cache() calls (cache_builds())
  bigint cache_version;   // fix_bonds->bond_version when built
  int ncache, maxcache;   // bonds cached / allocated
  int *bstart;            // first cached bond of local atom i (size nlocal+1)
  int *bj;                // local or ghost index of the partner (closest image)
  double *br0;            // reference length
  double *bwv;            // omega * nu (symmetric in i, j)
  double *be;             // extension e = r - r0 of the current state
  double *brinv;          // 1/r of the current state (0 if r == 0)
  int *bk;                // the bond's slot in the family of atom i; -1 once broken
  int maxstart;

  // threads of the bond loops: 1 here, package omp's count in peri/unsat/omp.
  // Thread t takes the local atoms [trange[t], trange[t+1]) (about equal numbers
  // of cached bonds) and writes the ends j it does not own into its own part of
  // tbuf; the owner of atom i then adds the parts of threads 0..t in that order,
  // so a given thread count gives the same sums on every run
  int nthreads = 1;
  std::vector<int> trange;
  std::vector<double> tbuf;
  int thread_ranges(int nlocal);    // fills trange; returns the threads used
  double *thread_buffer(int nth, int width, int nlocal);    // nth parts of width * nlocal
  void theta_range(int lo, int hi, double *th);
  void theta_range_bound(int lo, int hi, double *th);
  template <bool BOUND> void theta_loop(int lo, int hi, double *th);
  void force_range(int lo, int hi, int eflag, int vflag, double *fo, double *dev, double *va,
                   double *v);
  void force_range_plain(int lo, int hi, double *fo);
  void force_range_bound(int lo, int hi, double *fo);
  template <bool EFLAG, bool VFLAG, bool BOUND>
  void force_loop(int lo, int hi, double *fo, double *dev, double *va, double *v);
  void state_passes(bool bound);    // compute_state, with the bound's first pass if bound

  // the stiffness bound taken along by a force evaluation (request_bound)
  int bound_request = 0;     // 0 none, 1 row bound, 2 with blocks
  int bound_fusing = 0;      // the same, in the evaluation under way
  bool bound_rows_only = false;    // which computes only the rows of rowlist
  bigint coef_version = 0;   // bumped when a point's suction or type changed
  bigint base_coef = -1;     // coef_version of the base
  bigint bound_eval = -1;    // neval of the evaluation whose bound kstiff/bstiff hold
  int bound_kind = 0;        // and its kind (1, 2)
  std::vector<double> bstiff;    // its blocks (6 per local atom)
  void grow_stiff();
  void bound_start();                // the bound's passes before their bonds
  void bound_scale(double *blocks);  // the first pass's per-atom factors (and S terms)
  void bound_factors();              // those, between the passes, also to the ghosts
  void bound_finish();               // after the second pass: the S_i terms of the row bound
  // the bonds' part of the last recording bound (the masses' base, local
  // rows), its kind, and whether it holds for the current cache
  std::vector<double> kbase, bbase;
  int base_kind = 0;
  std::vector<char> fam_changed;     // per local atom: lost a bond since the base
  std::vector<int> rowlist;          // local atoms whose rows are bounded anew (bound_select_rows)
  std::vector<double> bchanged;      // fam_changed, local and ghost (COMM_ROWS)
  bool bound_rows_possible(int kind) const;
  void bound_select_rows();
  void bound_rows_pass();            // the second pass for the rows of rowlist
  // the cache entries by partner: for atom a (local or ghost) entries
  // tstart[a] .. tstart[a + 1] - 1 of tentry (and their owners, towner), in
  // the cache's order (built with it)
  std::vector<int> tstart, tentry, towner;
  void bound_commit(bool rows_only); // the base from the bound just made (or merged into it)

  enum { COMM_COEF = 0, COMM_STIFF = 1, COMM_BLOCK = 2, COMM_STIFF2 = 3, COMM_ROWS = 4 };
  int comm_mode;          // what the forward/reverse communication carries (COMM_*)
  int nmax_stiff;         // allocated length of the stiffness-bound scratch
  // per atom: |dA_i/dtheta_i| (3/m_i) sum omega nu r0 V_j; from nmax_stiff on,
  // the blocks' g_i (1 + rho_i) (stiffness_blocks_start)
  double *gstiff;
  double *kstiff;         // per atom: row bound being accumulated (local + ghost)
  double *sstiff;         // per atom: sum_j omega nu V_i V_j r0 n_ij (3 per atom)
  std::vector<double> cblock;    // blocks: contact bounds being accumulated (local + ghost)

  // contact candidates: the pairs of the neighbour list within 1.1 x 2 r_sh +
  // 2 skin after its last build (no pair can come closer than the contact reach
  // before the next build), as flat (i, j) indices, in the list's order, with
  // the contact distance d = min(0.9 |X_i - X_j|, 2 r_sh) of each (the
  // reference positions do not move)
  std::vector<int> cpair;
  std::vector<double> cdist;
  bigint cpair_version = 0;     // bumped whenever the candidates are made anew
  std::vector<char> ccounted;    // per candidate: counted by the last stiffness_bound
  bigint ccounted_version = -1;  // cpair_version of ccounted
  bigint ncontact_outside = 0;   // contacts_outside_bound()
  bigint cpair_builds = -1;    // cache_builds() when made
  int cpair_inum = -1;
  const class NeighList *cpair_list = nullptr;
  // per candidate: the slot of j in i's partner list (-1: never bonded); and
  // the candidates without an intact bond, in the candidates' order, as of
  // bond_version cfree_version (an intact bond keeps a pair out of contact)
  std::vector<int> cslot;
  std::vector<int> cfree;
  bigint cfree_version = -1;
  void contact_candidates();
  const std::vector<int> &contact_unbonded();

  void allocate();
  void compute_contact();
  void grow_peratom();
  void destroy_peratom();
  void build_cache();
  void refresh_cache(const std::vector<std::array<int, 2>> &broken);
  double stiffness_blocks_start(double *block, int i, double hsum, double g) const;
  void family_sums(int i);    // mintact, vintact, mfrozen, gfrozen, damage of local atom i
  double *be_dev_scratch();
};

}    // namespace LAMMPS_NS

#endif
