/* ----------------------------------------------------------------------
   peri-unsat: the modes of command peri/unsat/relax (see the header)
------------------------------------------------------------------------- */

#include "peri_unsat_relax_modes.h"

#include "comm.h"
#include "error.h"
#include "fix_peri_unsat_dynamics.h"
#include "modify.h"
#include "pair_peri_unsat.h"
#include "timer.h"
#include "update.h"

#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;

namespace {

using Step = RelaxPeriUnsat::Step;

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
    return fmt::format("mode {} (ftol between passes {:g}), at most {} passes and", name(),
                       ftol_pass, staggered ? run.max_passes : 1);
  }

  void load_step(Step &sp) override
  {
    if (adapt <= 0.0 || run.breakers.empty() || run.loads.empty() || run.nsteps == 0)
      run.equal_substeps(sp, [this](Step &s) { break_relax(s, false); });
    else
      adaptive_substeps(sp);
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
        run.relax(tol, run.budget - st.evals, st);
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
      run.relax(sp.ftol_abs, run.budget - st.evals, st);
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
   mode dynamic: damped explicit dynamics (internal fix PERI_UNSAT_DYNAMICS)
     check N              steps between bond checks (10)
     mass adr | physical  fictitious masses with dt = 1 (adaptive dynamic
                          relaxation) or rho V with the stable time step
     safety s             fraction of the stable time step (0.9)
------------------------------------------------------------------------- */

class Dynamic : public RelaxMode {
 public:
  Dynamic(LAMMPS *lmp, RelaxPeriUnsat &run) : RelaxMode(lmp, run) {}
  const char *name() const override { return "dynamic"; }
  const char *kind() const override { return "dynamic"; }
  std::vector<std::string> keywords() const override { return {"check", "mass", "safety"}; }

  int keyword(int, char **arg, int iarg) override
  {
    const std::string key = arg[iarg];
    const char *val = arg[iarg + 1];
    if (key == "check") {
      check_every = utils::inumeric(FLERR, val, false, lmp);
      if (check_every < 1) error->all(FLERR, "peri/unsat/relax: check {} must be >= 1", check_every);
    } else if (key == "mass") {
      if (strcmp(val, "adr") == 0) physical_mass = 0;
      else if (strcmp(val, "physical") == 0) physical_mass = 1;
      else error->all(FLERR, "peri/unsat/relax: mass '{}' must be adr or physical", val);
    } else {
      safety = utils::numeric(FLERR, val, false, lmp);
      if (!(safety > 0.0 && safety <= 1.0))
        error->all(FLERR, "peri/unsat/relax: safety {} must be in (0, 1] (the fraction of the "
                   "stable time step)", val);
    }
    return 2;
  }

  void setup() override
  {
    dyn = dynamic_cast<FixPeriUnsatDynamics *>(modify->get_fix_by_id("PERI_UNSAT_DYNAMICS"));
    if (!dyn) {
      FixPeriUnsatDynamics::creating = 1;
      dyn = dynamic_cast<FixPeriUnsatDynamics *>(
          modify->add_fix("PERI_UNSAT_DYNAMICS all PERI_UNSAT_DYNAMICS"));
      FixPeriUnsatDynamics::creating = 0;
    }
    dyn->configure(physical_mass, safety);
    for (auto *f : modify->get_fix_list())
      if (f->time_integrate && f != dyn)
        error->all(FLERR, "peri/unsat/relax: mode dynamic integrates the atoms itself; fix "
                       "{} (style {}) integrates them too: unfix it first", f->id, f->style);
  }

  std::string header() const override
  {
    return fmt::format("mode dynamic (bond checks every {} steps, mass {}, safety {:g}), at most",
                       check_every, physical_mass ? "physical" : "adr", safety);
  }

  void load_step(Step &sp) override
  {
    run.equal_substeps(sp, [this](Step &s) { dynamic_relax(s); });
  }

  void finish() override
  {
    if (!dyn) return;    // a later run of the user's must not integrate with it
    modify->delete_fix("PERI_UNSAT_DYNAMICS");
    dyn = nullptr;
  }

 private:
  int check_every = 10;
  int physical_mass = 0;
  double safety = 0.9;
  FixPeriUnsatDynamics *dyn = nullptr;

  /* damped dynamics from the current positions (a fresh start of the
     motion), bonds checked every 'check' steps and broken when past their
     criterion, until a settled state (largest force and largest motion
     force below the tolerance) breaks no bond, or the budget is spent */
  void dynamic_relax(Step &sp)
  {
    const double ftol_abs = sp.ftol_abs;
    auto &st = sp.st;
    PairPeriUnsat *pair = run.pair;
    const bigint step0 = update->ntimestep, eval0 = pair->neval;
    const double t0 = platform::walltime();
    double tnote = t0;
    int first = 1;
    st.stop = RelaxPeriUnsat::CONVERGED;
    st.lines_tried = "none (dynamics)";
    while (true) {
      const bigint used = st.evals + (pair->neval - eval0);
      if (used >= run.budget) {
        st.stop = RelaxPeriUnsat::BUDGET;
        break;
      }
      const int n = (int) MIN((bigint) check_every, run.budget - used);
      run.quietly(fmt::format("run {} pre {} post no", n, first ? "yes" : "no"));
      first = 0;
      if (run.timed_out()) {
        st.stop = RelaxPeriUnsat::TIMEOUT;
        break;
      }
      st.fnorm = run.force_norm_max();
      if (!std::isfinite(st.fnorm))
        error->all(FLERR, "peri/unsat/relax: the force norm is not finite in mode dynamic; "
                       "the load or the material gives no finite equilibrium");
      const bool settled = st.fnorm <= ftol_abs && dyn->motion_force() <= ftol_abs;
      const bigint nb = run.break_bonds(1);
      sp.passes++;
      if (nb > 0) {
        sp.broken += nb;
        dyn->update_mass(1);
      } else if (settled) {
        run.commit_accepted();
        break;
      }
      run.progress_note(tnote, [&](double now) {
        return fmt::format("dynamics after {:.0f} s: {} steps, {} bonds broken, largest force "
                           "{:.4g} (tolerance {:.4g})", now - t0, update->ntimestep - step0,
                           sp.broken, st.fnorm, ftol_abs);
      });
    }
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
