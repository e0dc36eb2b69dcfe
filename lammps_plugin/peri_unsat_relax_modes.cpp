/* ----------------------------------------------------------------------
   peri-unsat: the modes of command peri/unsat/relax (see the header)
------------------------------------------------------------------------- */

#include "peri_unsat_relax_modes.h"

#include "comm.h"
#include "error.h"
#include "fix_peri_unsat_dynamics.h"
#include "fix_peri_unsat_newton.h"
#include "modify.h"
#include "atom.h"
#include "pair_peri_unsat.h"
#include "peri_unsat_precond.h"
#include "peri_unsat_stepping.h"
#include "timer.h"
#include "update.h"

#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;

namespace {

using Step = RelaxPeriUnsat::Step;

/* the internal integrating fix of a mode (found, or created with its
   'creating' flag up), after checking that no other fix integrates the atoms */
template <class F> F *own_integrator(LAMMPS *lmp, const char *id, const char *what)
{
  for (auto *f : lmp->modify->get_fix_list())
    if (f->time_integrate && strcmp(f->id, id) != 0)
      lmp->error->all(FLERR, "peri/unsat/relax: mode {} the atoms itself; fix {} (style {}) "
                      "integrates them too: unfix it first", what, f->id, f->style);
  auto *fix = dynamic_cast<F *>(lmp->modify->get_fix_by_id(id));
  if (fix) return fix;
  F::creating = 1;
  fix = dynamic_cast<F *>(lmp->modify->add_fix(fmt::format("{} all {}", id, id)));
  F::creating = 0;
  return fix;
}

/* ----------------------------------------------------------------------
   quasi-static modes: every bond check at an equilibrium
     ftol/pass f2          looser tolerance of the relaxations between break
                           passes (>= ftol; default ftol)
     adapt eps [levels L]  halve a load step while its equilibrium puts a bond
                           past 1 + eps of its criterion
------------------------------------------------------------------------- */

class QuasiStatic : public RelaxMode {
 public:
  QuasiStatic(LAMMPS *lmp, RelaxPeriUnsat &run, bool staggered)
      : RelaxMode(lmp, run), staggered(staggered) {}
  const char *name() const override { return staggered ? "staggered" : "single"; }
  const char *kind() const override { return "quasi-static"; }
  std::vector<std::string> keywords() const override { return {"ftol/pass", "adapt"}; }

  int keyword(int narg, char **arg, int iarg) override
  {
    const std::string key = arg[iarg];
    if (key != "ftol/pass" && key != "adapt") return 0;
    if (key == "ftol/pass") {
      ftol_pass = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
      if (!(ftol_pass > 0.0) || !std::isfinite(ftol_pass))
        error->all(FLERR, "peri/unsat/relax: relative {} {} must be positive and finite", key,
                   ftol_pass);
      return 2;
    }
    adapt = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
    if (!(adapt > 0.0) || !std::isfinite(adapt))
      error->all(FLERR, "peri/unsat/relax: adapt {} must be positive (the tolerated excess "
                 "over a bond's criterion, e.g. 0.05)", arg[iarg + 1]);
    if (iarg + 3 < narg && strcmp(arg[iarg + 2], "levels") == 0) {
      levels = utils::inumeric(FLERR, arg[iarg + 3], false, lmp);
      if (levels < 0 || levels > 40)
        error->all(FLERR, "peri/unsat/relax: adapt levels {} must be in 0..40", levels);
      return 4;
    }
    return 2;
  }

  void check() override
  {
    if (run.dstress > 0.0 && adapt > 0.0)
      error->all(FLERR, "peri/unsat/relax: dstress and adapt both sub-step the load; use one");
    if (ftol_pass < 0.0) ftol_pass = run.ftol_rel;
    if (ftol_pass < run.ftol_rel)
      error->all(FLERR, "peri/unsat/relax: ftol/pass {} must be >= ftol {}", ftol_pass,
                     run.ftol_rel);
  }

  void setup() override
  {
    if (adapt > 0.0 && !run.can_substep())
      error->all(FLERR, "peri/unsat/relax: adapt sub-steps a suction ramp; with a load that "
                 "advances in time (fix peri/unsat/flow) the load step is its time step 'flow "
                 "dt'");
  }

  std::string header() const override
  {
    return fmt::format("mode {} ({}ftol between passes {:g}), at most {} passes and", name(),
                       solver(), ftol_pass, staggered ? run.max_passes : 1);
  }
  virtual std::string solver() const { return ""; }    // the relaxation, for the header

  void load_step(Step &sp) override
  {
    if (adapt <= 0.0 || run.breakers.empty() || run.loads.empty() || run.nsteps == 0)
      run.equal_substeps(sp, [this](Step &s) { break_relax(s, false); });
    else
      adaptive_substeps(sp);
  }

 protected:
  // relax the current load to ftol_abs within evals_left force evaluations
  virtual void relax(double ftol_abs, bigint evals_left, RelaxPeriUnsat::MinStats &st)
  {
    run.relax(ftol_abs, evals_left, st);    // LAMMPS' minimizer
  }

 private:
  bool staggered;
  double ftol_pass = -1.0;    // relative tolerance of passes after a break (< 0: = ftol)
  double adapt = 0.0;         // > 0: sub-step while a bond would pass 1 + adapt of its criterion
  int levels = 6;             // at most 2^levels sub-steps of one load step

  /* break-relax passes from a state relaxed to ftol (relaxed) or not: the
     relaxations after a break are at ftol/pass, a state that breaks nothing
     is confirmed at ftol.  Returns with st.stop != CONVERGED if a relaxation
     failed (then nothing was broken at that state). */
  void break_relax(Step &sp, bool relaxed)
  {
    auto &st = sp.st;
    double tol = sp.ftol_abs;
    while (true) {
      if (!relaxed) {
        relax(tol, run.budget - st.evals, st);
        sp.passes++;
        if (st.stop != RelaxPeriUnsat::CONVERGED) return;    // never break at an unconverged state
      }
      relaxed = false;
      const bigint nb = run.break_bonds(!staggered);
      sp.broken += nb;
      run.commit_accepted();
      if (!staggered) return;
      if (nb == 0) {
        if (tol <= sp.ftol_abs) return;
        tol = sp.ftol_abs;    // confirm the crack set at the user's tolerance
        continue;
      }
      tol = ftol_pass * sp.fload;
      if (sp.passes >= run.max_passes || st.evals >= run.budget) {
        sp.cap = 1;
        run.tot.capped++;
        if (comm->me == 0) {
          const bool passes = sp.passes >= run.max_passes;
          error->warning(
              FLERR, "peri/unsat/relax: load step {} hit the cap of {} with bonds still "
              "breaking; raise '{}' for an equilibrium crack set", sp.kshow,
              passes ? fmt::format("{} break-relax passes", run.max_passes)
                     : fmt::format("{} force evaluations", run.budget),
              passes ? "passes" : "budget");
        }
        return;
      }
      run.progress_note(sp.tnote, [&](double now) {
        return fmt::format("load step {} still breaking after {:.0f} s: pass {}, {} bonds "
                           "broken, {} force evaluations", sp.kshow, now - sp.t0, sp.passes,
                           sp.broken, st.evals);
      });
    }
  }

  /* adaptive sub-steps: a trial load whose equilibrium puts some bond past
     1 + adapt of its criterion is halved (down to 2^-levels of the step), so
     bonds cross their threshold a few at a time */
  void adaptive_substeps(Step &sp)
  {
    auto &st = sp.st;
    double ta = 0.0, tb = 1.0;
    const double dtmin = std::ldexp(1.0, -levels);
    while (true) {
      run.set_load(sp, tb);
      relax(sp.ftol_abs, run.budget - st.evals, st);
      sp.passes++;
      if (st.stop != RelaxPeriUnsat::CONVERGED) break;
      if (run.peek_bonds() > 1.0 + adapt && tb - ta > dtmin * (1.0 + 1.0e-12)) {
        tb = 0.5 * (ta + tb);
        run.tot.nbisect++;
        continue;
      }
      const bigint before = sp.broken;
      break_relax(sp, true);
      if (st.stop != RelaxPeriUnsat::CONVERGED || sp.cap) break;
      sp.nsub++;
      if (tb < 1.0 || sp.nsub > 1)
        run.sub_step_note(sp, fmt::format("{} at t = {:.6g}", sp.nsub, tb), sp.broken - before);
      if (tb >= 1.0) break;
      run.state_accept(sp);
      const double dt = tb - ta;
      ta = tb;
      tb = MIN(1.0, ta + 2.0 * dt);    // grow the sub-step again while bonds allow
    }
  }
};

/* ----------------------------------------------------------------------
   mode newton: quasi-static (as staggered) with every relaxation by
   Newton-Krylov iterations preconditioned by the factored bond stiffness
   (internal fix PERI_UNSAT_NEWTON); LAMMPS' minimizer takes over a
   relaxation that stalls (the table's "lines tried" then name it)
     eta e        relative tolerance of each Newton iteration's linear solve
                  (0.1)
     refactor n   refactor the preconditioner after bonds broke once a Newton
                  iteration needed more than n CG iterations (20; 0: after
                  every break)
------------------------------------------------------------------------- */

class Newton : public QuasiStatic {
 public:
  Newton(LAMMPS *lmp, RelaxPeriUnsat &run) : QuasiStatic(lmp, run, true) {}
  const char *name() const override { return "newton"; }
  std::vector<std::string> keywords() const override
  {
    auto k = QuasiStatic::keywords();
    k.insert(k.end(), {"eta", "refactor"});
    return k;
  }

  int keyword(int narg, char **arg, int iarg) override
  {
    const std::string key = arg[iarg];
    if (key == "eta") {
      eta = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
      if (!(eta > 0.0 && eta < 1.0))
        error->all(FLERR, "peri/unsat/relax: eta {} must be in (0, 1) (the relative tolerance "
                   "of a Newton iteration's linear solve)", arg[iarg + 1]);
      return 2;
    }
    if (key == "refactor") {
      refactor = utils::inumeric(FLERR, arg[iarg + 1], false, lmp);
      if (refactor < 0)
        error->all(FLERR, "peri/unsat/relax: refactor {} must be >= 0 (CG iterations of a "
                   "Newton iteration that call for a new preconditioner after bonds broke)",
                   refactor);
      return 2;
    }
    return QuasiStatic::keyword(narg, arg, iarg);
  }

  void setup() override
  {
    QuasiStatic::setup();
    PairPeriUnsat *pair = run.pair;
    for (auto *f : modify->get_fix_list()) {
      if (strcmp(f->style, "setforce") != 0) continue;
      // a held point must be of a frozen type: the preconditioner has no row for it
      int bad = 0, all;
      for (int i = 0; i < atom->nlocal; i++)
        if ((atom->mask[i] & f->groupbit) && !pair->frozen[atom->type[i]]) bad = atom->type[i];
      MPI_Allreduce(&bad, &all, 1, MPI_INT, MPI_MAX, world);
      if (all)
        error->all(FLERR, "peri/unsat/relax: mode newton holds exactly the points of the pair's "
                   "frozen types; fix {} (setforce) acts on points of type {}, which pair_style "
                   "peri/unsat does not freeze: add the type to its keyword frozen", f->id, all);
    }
    fix = own_integrator<FixPeriUnsatNewton>(lmp, "PERI_UNSAT_NEWTON", "newton moves");
  }

  std::string solver() const override
  {
    return fmt::format("Newton-Krylov, eta {:g}, refactor {}; ", eta, refactor);
  }

  void finish() override
  {
    if (!fix) return;
    PeriUnsatPrecond *pc = fix->precond();
    if (comm->me == 0)
      utils::logmesg(lmp, "peri/unsat/relax: mode newton: {} Newton iterations, {} CG "
                     "iterations, {} step halvings, {} steps cut to dmax; preconditioner {} rows, {} nonzeros ({} in its "
                     "factor), factored {} times in {:.3g} s, solves {:.3g} s\n", fix->newton_iters,
                     fix->cg_iters, fix->halvings, fix->ncapped, pc->ndof, pc->nnz, pc->nnz_factor, pc->nfactor, pc->tfactor,
                     pc->tsolve);
    modify->delete_fix("PERI_UNSAT_NEWTON");    // a later run of the user's must not move atoms
    fix = nullptr;
  }

 protected:
  void relax(double ftol_abs, bigint evals_left, RelaxPeriUnsat::MinStats &st) override
  {
    if (evals_left <= 0) {
      st.stop = RelaxPeriUnsat::BUDGET;
      return;
    }
    PairPeriUnsat *pair = run.pair;
    const bigint step0 = update->ntimestep, eval0 = pair->neval;
    fix->begin(ftol_abs, eta, MAX_NEWTON, refactor, run.step_cap());
    // one evaluation per step, the first in the run's set-up: evals_left - 1 steps
    const bigint nrun = MIN(evals_left - 1, (bigint) MAXSMALLINT);
    run.quietly(fmt::format("run {} pre yes post no", nrun));
    const int res = fix->result();
    if (res != FixPeriUnsatNewton::RUNNING) timer->reset_timeout();    // the fix ended the run
    const bigint evals = pair->neval - eval0;
    st.iters += update->ntimestep - step0;
    st.evals += evals;
    st.fnorm = run.force_norm_max();
    if (!std::isfinite(st.fnorm))
      error->all(FLERR, "peri/unsat/relax: the force norm is not finite in mode newton; the "
                 "load or the material gives no finite equilibrium");
    st.lines_tried = "newton";
    if (res == FixPeriUnsatNewton::CONVERGED) {
      st.stop = RelaxPeriUnsat::CONVERGED;
    } else if (run.timed_out()) {
      st.stop = RelaxPeriUnsat::TIMEOUT;
    } else if (res == FixPeriUnsatNewton::RUNNING) {
      st.stop = RelaxPeriUnsat::BUDGET;
    } else {
      // stalled: LAMMPS' minimizer from here, named in the table
      RelaxPeriUnsat::MinStats more;
      run.relax(ftol_abs, evals_left - evals, more);
      st.iters += more.iters;
      st.evals += more.evals;
      st.fnorm = more.fnorm;
      st.stop = more.stop;
      st.lines_tried += ", then " + more.lines_tried;
    }
  }

 private:
  static constexpr int MAX_NEWTON = 50;
  double eta = 0.1;
  int refactor = 20;
  FixPeriUnsatNewton *fix = nullptr;
};

/* ----------------------------------------------------------------------
   mode dynamic: damped explicit dynamics (internal fix PERI_UNSAT_DYNAMICS)
     check N              steps between bond checks (10)
     mass adr | block | physical
                          fictitious masses with dt = 1 (adaptive dynamic
                          relaxation): scalar, or 3x3 blocks of the
                          block-diagonal stiffness bound; or rho V with the
                          stable time step
     safety s             fraction of the stable time step (0.9)
     damp d               the damping as a share of the critical damping of
                          the motion's current frequency, 2 omega (1)
------------------------------------------------------------------------- */

class Dynamic : public RelaxMode {
 public:
  Dynamic(LAMMPS *lmp, RelaxPeriUnsat &run) : RelaxMode(lmp, run) {}
  const char *name() const override { return "dynamic"; }
  const char *kind() const override { return "dynamic"; }
  std::vector<std::string> keywords() const override
  {
    return {"check", "mass", "safety", "damp"};
  }

  int keyword(int, char **arg, int iarg) override
  {
    const std::string key = arg[iarg];
    const char *val = arg[iarg + 1];
    if (key == "check") {
      check_every = utils::inumeric(FLERR, val, false, lmp);
      if (check_every < 1) error->all(FLERR, "peri/unsat/relax: check {} must be >= 1", check_every);
    } else if (key == "mass") {
      static_assert(FixPeriUnsatDynamics::NMASS == 3, "the message names three masses");
      const auto &names = FixPeriUnsatDynamics::MASS_NAMES;
      mass_kind = -1;
      for (int k = 0; k < FixPeriUnsatDynamics::NMASS; k++)
        if (strcmp(val, names[k]) == 0) mass_kind = k;
      if (mass_kind < 0)
        error->all(FLERR, "peri/unsat/relax: mass '{}' must be {}, {} or {}", val, names[0],
                   names[1], names[2]);
    } else {
      // safety and damp: shares in (0, 1]
      const double v = utils::numeric(FLERR, val, false, lmp);
      const bool is_safety = key == "safety";
      if (!(v > 0.0 && v <= 1.0))
        error->all(FLERR, "peri/unsat/relax: {} {} must be in (0, 1] ({})", key, val,
                   is_safety ? "the fraction of the stable time step"
                             : "the share of the critical damping 2 omega");
      (is_safety ? safety : damp) = v;
    }
    return 2;
  }

  void setup() override
  {
    dyn = own_integrator<FixPeriUnsatDynamics>(lmp, "PERI_UNSAT_DYNAMICS", "dynamic integrates");
    dyn->configure(mass_kind, safety, damp);
    screen_counts(screen0);
    rows0[0] = run.pair->bound_rows_renewed;
    rows0[1] = run.pair->bound_rows_offered;
  }

  std::string header() const override
  {
    return fmt::format("mode dynamic (bond checks every {} steps, mass {}, safety {:g}, damp "
                       "{:g}), at most", check_every, FixPeriUnsatDynamics::MASS_NAMES[mass_kind],
                       safety, damp);
  }

  void load_step(Step &sp) override
  {
    run.equal_substeps(sp, [this](Step &s) { dynamic_relax(s); });
  }

  void finish() override
  {
    if (!dyn) return;    // a later run of the user's must not integrate with it
    bigint now[3];
    screen_counts(now);
    bigint rows[2] = {run.pair->bound_rows_renewed - rows0[0],
                      run.pair->bound_rows_offered - rows0[1]}, rows_all[2];
    MPI_Allreduce(rows, rows_all, 2, MPI_LMP_BIGINT, MPI_SUM, world);
    if (comm->me == 0) {
      utils::logmesg(lmp, "peri/unsat/relax: mode dynamic: masses made anew {} times between "
                     "bond checks, for contacts that engaged outside their bound\n", dyn->nrenew);
      const bigint n = now[0] - screen0[0], ev = now[1] - screen0[1], pl = now[2] - screen0[2];
      utils::logmesg(lmp, "peri/unsat/relax: mode dynamic: {} bond checks screened, evaluating "
                     "{:.1f} % of their planned bonds\n", n, pl > 0 ? 100.0 * ev / pl : 0.0);
      if (rows_all[1] > 0)
        utils::logmesg(lmp, "peri/unsat/relax: mode dynamic: masses after breaks: {:.1f} % of "
                       "their rows bounded anew\n", 100.0 * rows_all[0] / rows_all[1]);
    }
    modify->delete_fix("PERI_UNSAT_DYNAMICS");
    dyn = nullptr;
  }

 private:
  int check_every = 10;
  int mass_kind = FixPeriUnsatDynamics::ADR;
  double safety = 0.9;
  double damp = 1.0;
  FixPeriUnsatDynamics *dyn = nullptr;
  bigint screen0[3] = {0, 0, 0};    // the breakers' screen counts at setup
  bigint rows0[2] = {0, 0};         // the pair's rows of bounds after breaks at setup

  void screen_counts(bigint *out) const
  {
    out[0] = out[1] = out[2] = 0;
    for (auto *b : run.breakers) {
      bigint c[3];
      b->screen_counts(c[0], c[1], c[2]);
      for (int q = 0; q < 3; q++) out[q] += c[q];
    }
  }

  /* damped dynamics from the current positions (a fresh start of the
     motion), bonds checked every 'check' steps and broken when past their
     criterion, until a settled state (largest force and largest motion
     force below the tolerance) breaks no bond, or the budget is spent.  One
     LAMMPS run, checked by the dynamics fix at the end of its steps, so that
     LAMMPS tallies the energy and virial once, at the end */
  void dynamic_relax(Step &sp)
  {
    const double ftol_abs = sp.ftol_abs;
    auto &st = sp.st;
    PairPeriUnsat *pair = run.pair;
    const bigint step0 = update->ntimestep, eval0 = pair->neval;
    const double t0 = platform::walltime();
    double tnote = t0;
    st.stop = RelaxPeriUnsat::CONVERGED;
    st.lines_tried = "none (dynamics)";
    if (st.evals >= run.budget) {
      st.stop = RelaxPeriUnsat::BUDGET;
      return;
    }
    // the run's set-up evaluates the forces once, then one per step: the
    // budget's last evaluation is the last step's (at least one step)
    const bigint nsteps = MAX((bigint) 1, MIN(run.budget - st.evals - 1, (bigint) MAXSMALLINT));
    // the check refers to this call's locals: it goes when the call ends, by
    // an error too (the fix outlives an aborted command)
    struct Unwatch {
      FixPeriUnsatDynamics *fix;
      ~Unwatch() { fix->unwatch(); }
    } unwatch{dyn};
    dyn->watch(check_every, [&]() -> int {
      if (run.timed_out()) {
        st.stop = RelaxPeriUnsat::TIMEOUT;
        return 2;
      }
      st.fnorm = run.force_norm_max();
      if (!std::isfinite(st.fnorm))
        error->all(FLERR, "peri/unsat/relax: the force norm is not finite in mode dynamic; "
                       "the load or the material gives no finite equilibrium");
      const bool settled = st.fnorm <= ftol_abs && dyn->motion_force() <= ftol_abs;
      // a check on the way may leave out the bonds a bound keeps below their
      // criterion; the check of a settled state, which may end the load
      // step, evaluates every bond (its history and f_ID[4] are exact).  The
      // step's force evaluation was at these positions and bonds, so the
      // pair's state is current
      const bigint nb = run.break_bonds(1, settled ? 0 : 1, 1);
      sp.passes++;
      if (nb > 0) {
        sp.broken += nb;
        dyn->masses_after_breaks();
      } else if (settled) {
        run.commit_accepted();
        return 1;
      }
      run.progress_note(tnote, [&](double now) {
        return fmt::format("dynamics after {:.0f} s: {} steps, {} bonds broken, largest force "
                           "{:.4g} (tolerance {:.4g})", now - t0, update->ntimestep - step0,
                           sp.broken, st.fnorm, ftol_abs);
      });
      return 0;
    });
    run.quietly(fmt::format("run {} pre yes post no", nsteps));
    if (!dyn->ended_by_check())
      st.stop = run.timed_out() ? RelaxPeriUnsat::TIMEOUT : RelaxPeriUnsat::BUDGET;
    st.iters += update->ntimestep - step0;
    st.evals += pair->neval - eval0;
  }
};

/* ----------------------------------------------------------------------
   the registry: a mode's name and how to make it, in the order the
   messages list them
------------------------------------------------------------------------- */

struct ModeEntry {
  const char *name;
  std::unique_ptr<RelaxMode> (*make)(LAMMPS *, RelaxPeriUnsat &);
};

const ModeEntry MODES[] = {
    {"staggered", [](LAMMPS *l, RelaxPeriUnsat &r) -> std::unique_ptr<RelaxMode> {
       return std::make_unique<QuasiStatic>(l, r, true); }},
    {"single", [](LAMMPS *l, RelaxPeriUnsat &r) -> std::unique_ptr<RelaxMode> {
       return std::make_unique<QuasiStatic>(l, r, false); }},
    {"dynamic", [](LAMMPS *l, RelaxPeriUnsat &r) -> std::unique_ptr<RelaxMode> {
       return std::make_unique<Dynamic>(l, r); }},
    {"newton", [](LAMMPS *l, RelaxPeriUnsat &r) -> std::unique_ptr<RelaxMode> {
       return std::make_unique<Newton>(l, r); }},
};

}    // namespace

std::unique_ptr<RelaxMode> RelaxMode::create(const std::string &name, LAMMPS *lmp,
                                             RelaxPeriUnsat &run)
{
  for (const auto &m : MODES)
    if (name == m.name) return m.make(lmp, run);
  return nullptr;
}

std::vector<std::string> RelaxMode::names()
{
  std::vector<std::string> all;
  for (const auto &m : MODES) all.emplace_back(m.name);
  return all;
}
