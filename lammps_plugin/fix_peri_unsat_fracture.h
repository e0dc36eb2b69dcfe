/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: fix peri/unsat/fracture
   Bond breaking for pair_style peri/unsat by the energy criterion (bond work
   w >= w_c = 4 G0 / (pi delta^4)) and/or the critical stretch criterion
   (mechanical stretch > s_c), per pair of atom types, optionally with a
   tangential criterion (the relative displacement of the bond's ends across
   it, free of the local rotation and of free shrinkage, > gamma_c r0) under an
   elliptic envelope with the stretch.  Bonds are evaluated
   and broken only when evaluate() is called at an accepted (converged)
   state, by command peri/unsat/relax; never inside a force evaluation.
   Points left without any intact bond are held in place (zero force).
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_FIX_FRACTURE_H
#define PERI_UNSAT_FIX_FRACTURE_H

#include "fix.h"
#include "peri_unsat_stepping.h"

#include <vector>

namespace LAMMPS_NS {

class FixPeriUnsatFracture : public Fix, public PeriUnsatBreaking {
 public:
  FixPeriUnsatFracture(class LAMMPS *, int, char **);
  ~FixPeriUnsatFracture() override;
  int setmask() override;
  void init() override;
  void setup(int) override;
  void min_setup(int) override;
  void post_force(int) override;
  void min_post_force(int) override;
  double compute_vector(int) override;
  int pack_forward_comm(int, int *, double *, int, int *) override;
  void unpack_forward_comm(int, int, double *) override;
  int pack_reverse_comm(int, int, double *) override;
  void unpack_reverse_comm(int, int *, double *) override;

  // accumulate the bond work of the current (accepted) state and, if
  // do_break, break the bonds past their criterion: all of them if
  // all_at_once, else those within the sequential band of the most critical
  // one.  Returns the number of bonds broken (global, each counted once).
  // With screen (and all_at_once), only the bonds that the screen's bound
  // does not keep below their criterion are evaluated.  With current, the
  // pair's state is taken as it is (PeriUnsatBreaking).  Collective.
  bigint evaluate(int do_break, int all_at_once, int screen, int current) override;
  // the largest criterion ratio of the intact bonds at the current state, as
  // evaluate() would see it, without accepting the state.  Collective.
  double peek() override;
  bigint broken_total() const override { return nbroken_total; }
  void screen_counts(bigint &checks, bigint &evaluated, bigint &planned) const override
  {
    checks = nscreened;
    evaluated = nscreen_eval;
    planned = nscreen_planned;
  }

  bigint nbroken_total;    // broken bonds in the system (each counted once)
  bigint nbroken_last;     // broken by the last evaluate()

 private:
  double **g0;      // fracture energy of I-J bonds (J/m^2); 0 = no energy criterion
  double **scrit;   // critical mechanical stretch of I-J bonds; 0 = no stretch criterion
  double **gcrit;   // critical tangential strain of I-J bonds (rotation-free); 0 = none
  double **wcrit;   // 4 G0 / (pi delta_IJ^4), set in init()
  int **scatter;    // strength scatter of I-J bonds: SCATTER_NONE, _WEIBULL or _NORMAL
  double **spar;    // its parameter: Weibull modulus m, or coefficient of variation
  int **spoint;     // 1: the factor is drawn per point, a bond takes the smaller of its ends'
  int **slaw;       // strength law of I-J bonds: STRENGTH_STRETCH (the criteria as given)
                    // or STRENGTH_BISHOP (they follow sigma_t0 + S_r s over the stiffness)
  double **st0;     // its sigma_t0, the tensile strength at saturation (pressure)
  bigint seed;      // seed of the per-bond strength factors
  double band;      // break bonds with ratio >= max(1, (1 - band) * max ratio); 1 = all
  double **ratio;   // scratch: criterion ratio of each bond at this evaluation (select local)
  int nratio_rows, nratio_cols;
  struct Hit {
    int i, k;
    double ratio;
  };
  std::vector<Hit> hits;    // the slots of the bonds at or past their criterion at this scan
  double rbelow_last;       // the scan's largest ratio below 1 (this rank)
  // per bond slot (i, k), the same shape as ratio: the strength factor of
  // the bond, kept with the partner tag it was drawn for (sfowner[i]: the
  // tag of atom i then), which gives the same number as drawing afresh
  double **sfactor;
  tagint **sfpartner;
  tagint *sfowner;
  void grow_slots();
  void destroy_slots();
  double bond_strength_factor(int i, int k, int itype, int jtype);

  // the scan's plan: what a scan looks up per bond and what does not change
  // while the atoms keep their indices (until the pair builds its bond cache
  // again, at the next neighbour build, or init), so every scan computes the same numbers as looking them up
  // afresh.  Per slot (i, k) of a local atom of a type with a tangential
  // criterion, at slot_start[i] + k: the partner's index j (local or ghost,
  // -1 if the bond was broken when planned), the reference vector xi = X_j -
  // X_i and the weight omega V_j of the deformation gradient.  The breakable
  // bonds in the order the scan evaluates them: ascending local atom and
  // slot, a bond between two local atoms once, at the end met first, with
  // the slot kr of the other end (-1 for a ghost partner), omega(r0), and
  // its criteria (the strength factor applied; st0 > 0: the Bishop law's
  // sigma_t0, applied at each scan)
  struct PlanSlot {
    int j;
    double w;
    double xi[3];
  };
  struct PlanBond {
    int i, k, j, kr, s;    // s: the slot's index in slots, -1 if not kept
    double om, wc, sc, gc, st0;
  };
  std::vector<int> slot_start;
  std::vector<PlanSlot> slots;
  std::vector<PlanBond> plan;
  bigint plan_builds;    // the pair's cache_builds() when planned; -1 = plan anew
  bigint plan_made;      // plans made so far (the screen's reference names its plan)
  int plan_nlocal, plan_nghost;
  void update_plan();
  int local;        // 1: the max ratio is that of the bond's neighbourhood, not the system's
  double *mbond;    // per atom: max ratio of its bonds (local + ghost)
  double *mnear;    // per atom: max of mbond over the atom and its family (local + ghost)
  double *commvec;  // which of the two the forward communication carries
  double **defgrad; // per atom (local + ghost): nonlocal deformation gradient F (row-major),
                    // its rotation R of F = R U, [18] = 1 if F was defined, and [19] a
                    // lower bound of the smallest singular value of F (1 / |F^-1|_F)
  int ndefgrad;
  int comm_what;    // what the forward communication carries: COMM_SCALAR or COMM_DEFGRAD
  int any_shear;    // 1 if some type pair has a tangential criterion
  std::vector<char> breakable_type;    // per type: some pair of it is breakable (init)
  std::vector<char> shear_type;        // per type: some pair of it has a tangential criterion
  double loose_tol;   // > 0: a point whose intact bonds span fewer dimensions than its
                      // reference family (eigenvalues of the shape tensor below loose_tol x
                      // the largest) loses its remaining breakable bonds; 0 = off
  double *looseflag;  // per atom (local + ghost): 1 if loose at this evaluation
  int nloose;
  int nmaxatom;
  bigint nisolated;       // points without an intact bond (held in place)
  double max_ratio;       // max over intact tension bonds of max(w/w_c, s/s_c)
  class PairPeriUnsat *pair;
  class FixPeriUnsatBonds *fix_bonds;

  void hold_isolated();
  void neighbourhood_max();
  // F of every local point, sent to the ghosts; with grad, also kcache
  void deformation_gradients(int grad);
  void grow_defgrad();
  void point_gradient(int i, int grad, int cached);
  int point_F(int i, int grad, int cached);
  void point_polar(int i);
  double tangential_strain(int i, int j, double r0, double pmean) const;
  double tangential_bound(int i, int j, double r0, const double *xi) const;
  // the bonds whose tangential strain a scan left out: an upper bound of
  // their ratio below 1 decides that they do not break; evaluate() computes
  // as many of them exactly as the largest ratio of the intact bonds needs
  struct Unresolved {
    double bound, rw, rs, gc, pmean, rr;
    int i, j;
  };
  std::vector<Unresolved> unresolved;
  // scan: evaluate the bonds at the current state (commit: accept it); with
  // screen, those the screen's bound does not decide (see below); with
  // current, without computing the pair's state anew
  double scan(int commit, int screen, int current = 0);
  // what scan evaluates of bond b of the plan (its index bi): criterion
  // ratio into ratio[][], work and state accepted with commit; with record,
  // the bond's reference for the screen (sref[bi])
  void scan_bond(const PlanBond &b, size_t bi, int commit, int record, const double *A,
                 const double *B, const double *P, const double *Fs, const double *Ss,
                 double &rmax, double &rbelow);

  // the screen.  An evaluation without screen that accepts its state (a
  // reference) keeps per local point its position, F, K^-1, intact volume
  // and load coefficients, and per planned bond an upper bound of its ratio
  // there and the slopes of a bound of the ratio's change with the relative
  // displacement of its ends and the change of their F since then.  A later
  // screened check evaluates only the bonds whose bound reaches 1 - 1e-6
  // (and those with an energy criterion, whose work is a path integral); see
  // doc/fix_peri_unsat_fracture.md.  The reference lasts while the plan and
  // the loads (suction) are those of the reference; a point that lost a bond
  // since then has its K^-1 and F computed anew.
  int screen_on;        // keyword screen yes|no
  struct ScreenRef {
    int i, j;           // the plan's ends
    double mix;         // upper bound of the ratio at the reference; INFINITY: evaluate
    double a;           // 1/(r0 s_c) + 1/(r0 gamma_c): slope in |delta eta|
    double b;           // |eta| / (r0 gamma_c) at the reference: slope in |delta R|
    double sig;         // lower bound of sigma_min((F_i + F_j)/2) at the reference
  };
  std::vector<ScreenRef> sref;
  int ref_valid;                           // 1: sref and the per-point reference hold
  bigint ref_plan;                         // plan_made of the reference
  std::vector<double> xref, vref, pref;    // per local point: position (3), intact volume,
                                           // load coefficients P, F, S (3)
  std::vector<double> fref;     // per local point: F at the reference (9)
  std::vector<double> kcache;   // per local point: K^-1 (9) and the regularisation added to
                                // K and N (-1: no F) at the reference
  std::vector<double> dsh, gsh, needf;    // per point (local + ghost): x - x_ref (3),
                                          // |F - F_ref|_F, 1 if its rotation is needed
  std::vector<size_t> todo;                // the plan's bonds a screened check evaluates
  bigint nscreened, nscreen_eval, nscreen_planned;    // screened checks, bonds evaluated
                                                      // in them and planned there (global)
  int screen_select();    // the screen's bonds into todo; 0 if the check must be full

  int reference_bond(int i, int k, double *xi, double &w) const;
  void reference_vector(int i, int j, double *xi) const;
  bigint break_loose();    // the loose-point rule; bonds broken here (each counted once)
  bool breakable(int itype, int jtype) const
  {
    return wcrit[itype][jtype] > 0.0 || scrit[itype][jtype] > 0.0 || gcrit[itype][jtype] > 0.0;
  }

 public:
  // strength factor of the bond between atoms with tags ti and tj (type pair
  // I-J): a pure function of the seed and the two tags; mean 1 per bond, or
  // (per point) the smaller of the two points' factors, each of mean 1
  double strength_factor(tagint ti, tagint tj, int itype, int jtype) const;
  double draw_factor(uint64_t a, uint64_t b, int kind, double p) const;
  enum { SCATTER_NONE = 0, SCATTER_WEIBULL = 1, SCATTER_NORMAL = 2 };
  enum { STRENGTH_STRETCH = 0, STRENGTH_BISHOP = 1 };
  enum { COMM_SCALAR = 0, COMM_DEFGRAD = 1, COMM_VEC3 = 2 };
  static constexpr int NDEFGRAD = 20;
  bigint count_broken();
};

}    // namespace LAMMPS_NS

#endif
