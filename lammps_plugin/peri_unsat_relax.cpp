/* ----------------------------------------------------------------------
   peri-unsat: command peri/unsat/relax

   peri/unsat/relax N keyword value ...
     N       load steps to run (0: relax and break at the current load only)
     mode    staggered | single | dynamic
                                      break-relax until no bond breaks, or one pass,
                                      or damped explicit dynamics with bond checks
                                      during the run until a settled state breaks none
     check   N                        dynamic: steps between bond checks (10)
     mass    adr | physical           dynamic: fictitious masses with dt = 1 (adaptive
                                      dynamic relaxation, default) or rho V with the
                                      stable time step
     safety  s                        dynamic: fraction of the stable step (0.9)
     passes  P                        cap on break-relax passes per load step (1000)
     ftol    f                        force tolerance relative to the load (1e-6):
                                      max_i |F_i| < f * Vbar^(2/3) * max(S_r s, 1e-6 K)
     ftol/pass f2                     looser tolerance of the relaxations between break
                                      passes (>= f; default f); the final state of every
                                      load step is confirmed at f
     maxiter M, maxeval M             per minimize (20000, 50000)
     budget  B                        force evaluations per load step (10 x maxeval)
     unconverged stop | continue      after a load step that cannot reach equilibrium:
                                      end the load stepping (default) or go on
     flow    dt                       with fix peri/unsat/flow: each load step first
                                      advances the flow by dt (time units), then relaxes
                                      at the suction field it leaves (the table's suction
                                      is then the mean over the soil)
     dstress ds                       split every load step into equal sub-steps (in
                                      suction) that raise the suction stress S_r s by at
                                      most ds (pressure units; at most 4096 sub-steps)
     adapt   eps [levels L]           halve a load step (down to 2^-L of it, L = 6) while
                                      its equilibrium puts a bond past 1 + eps of its
                                      criterion; the table's 'sub' counts the sub-steps
     warm    yes | no                 start each load step from the displacement
                                      extrapolated from the last two accepted states
     dmax    d                        min_modify dmax (default 1% of Vbar^(1/3))
     line    forcezero|quadratic|backtrack   min_modify line (forcezero)
     every   M "cmd" ["cmd" ...]      run commands after every M-th load step
     verbose yes | no                 show the output of every minimize (no)

   The solver is LAMMPS' minimize with the user's min_style (cg by default);
   this command sets etol = 0, ftol, dmax, norm max and the line search.
   Bonds are broken only at converged states: a relaxation that stops above
   the tolerance is retried with the other line searches, and if it still
   fails no bond is broken at that state and the step is reported as not
   converged, with the reason.
------------------------------------------------------------------------- */

#include "peri_unsat_relax.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "exceptions.h"
#include "fix_peri_unsat_bonds.h"
#include "fix_peri_unsat_suction.h"
#include "fix_peri_unsat_dynamics.h"
#include "fix_peri_unsat_fracture.h"
#include "fix_peri_unsat_flow.h"
#include "fix_peri_unsat_friction.h"
#include "fix_peri_unsat_relax_state.h"
#include "fix_suction_ramp.h"
#include "force.h"
#include "input.h"
#include "lammps.h"
#include "modify.h"
#include "pair_peri_unsat.h"
#include "timer.h"
#include "update.h"

#include <cmath>
#include <cstring>
#include <mpi.h>

using namespace LAMMPS_NS;

// the per-load-step table, declared once: header and rows are printed from it
// (pydriver/relax_table.py reads it: same names, same order)
namespace {
struct TableColumn {
  const char *name;
  int width;
  char kind;    // 'd' integer, 'g' 6 significant digits, 'e' 3 decimals, scientific
};
constexpr TableColumn TABLE[] = {{"step", 8, 'd'},   {"suction", 12, 'g'}, {"Sr*s", 12, 'g'},
                                 {"passes", 6, 'd'}, {"broken", 7, 'd'},   {"total", 9, 'd'},
                                 {"fnorm", 10, 'e'}, {"iters", 8, 'd'},    {"fevals", 8, 'd'},
                                 {"sub", 4, 'd'}};
constexpr int NTABLE = sizeof(TABLE) / sizeof(TABLE[0]);

std::string table_header()
{
  std::string line;
  for (int c = 0; c < NTABLE; c++)
    line += fmt::format("{}{:>{}}", c ? " " : "", TABLE[c].name, TABLE[c].width);
  return line + "\n";
}

std::string table_row(const double (&v)[NTABLE])
{
  std::string line;
  for (int c = 0; c < NTABLE; c++) {
    const int w = TABLE[c].width;
    if (c) line += " ";
    if (TABLE[c].kind == 'd')
      line += fmt::format("{:>{}}", static_cast<bigint>(v[c]), w);
    else if (TABLE[c].kind == 'g')
      line += fmt::format("{:>{}.6g}", v[c], w);
    else
      line += fmt::format("{:>{}.3e}", v[c], w);
  }
  return line;
}
}    // namespace

/* ---------------------------------------------------------------------- */

const char *RelaxPeriUnsat::stop_text(int stop)
{
  switch (stop) {
    case CONVERGED: return "converged";
    case MAXITER: return "maxiter";
    case MAXEVAL: return "maxeval";
    case TIMEOUT: return "timeout";
    case STALLED: return "line search stalled";
    case BUDGET: return "budget";
  }
  return "?";
}

/* ---------------------------------------------------------------------- */

void RelaxPeriUnsat::parse(int narg, char **arg)
{
  int iarg = 1;
  auto is_keyword = [](const std::string &w) {
    for (const char *k : {"mode", "check", "mass", "safety", "dstress", "passes", "ftol", "ftol/pass", "maxiter", "maxeval", "budget", "unconverged",
                          "adapt", "warm", "dmax", "verbose", "every", "line", "flow"})
      if (w == k) return true;
    return false;
  };
  // value checks shared by several keywords (the message names keyword, value and rule)
  auto relative_tol = [&](const std::string &key, const char *val) {
    const double v = utils::numeric(FLERR, val, false, lmp);
    if (!(v > 0.0) || !std::isfinite(v))
      error->all(FLERR, "peri/unsat/relax: relative {} {} must be positive and finite", key, v);
    return v;
  };
  auto count = [&](const std::string &key, const char *val) {
    const int v = utils::inumeric(FLERR, val, false, lmp);
    if (v < 1) error->all(FLERR, "peri/unsat/relax: {} {} must be >= 1", key, v);
    return v;
  };
  int given_dynamic_key = 0, given_pass_key = 0;
  std::string dynamic_key, pass_key;
  while (iarg < narg) {
    const std::string key = arg[iarg];
    if (iarg + 2 > narg) utils::missing_cmd_args(FLERR, "peri/unsat/relax " + key, error);
    const char *val = arg[iarg + 1];
    if (key == "mode") {
      dynamic = 0;
      if (strcmp(val, "staggered") == 0) staggered = 1;
      else if (strcmp(val, "single") == 0) staggered = 0;
      else if (strcmp(val, "dynamic") == 0) staggered = dynamic = 1;
      else
        error->all(FLERR, "peri/unsat/relax: mode '{}' must be staggered, single or dynamic", val);
    } else if (key == "flow") {
      flow_dt = utils::numeric(FLERR, val, false, lmp);
      if (!(flow_dt > 0.0) || !std::isfinite(flow_dt))
        error->all(FLERR, "peri/unsat/relax: flow {} must be positive (the physical time of "
                   "one load step, time units)", val);
    } else if (key == "dstress") {
      dstress = utils::numeric(FLERR, val, false, lmp);
      if (!(dstress > 0.0) || !std::isfinite(dstress))
        error->all(FLERR, "peri/unsat/relax: dstress {} must be positive (the largest rise of "
                   "the suction stress S_r s per sub-step, pressure units)", val);
    } else if (key == "check") {
      check = count(key, val);
      given_dynamic_key = 1;
      dynamic_key = key;
    } else if (key == "mass") {
      if (strcmp(val, "adr") == 0) physical_mass = 0;
      else if (strcmp(val, "physical") == 0) physical_mass = 1;
      else error->all(FLERR, "peri/unsat/relax: mass '{}' must be adr or physical", val);
      given_dynamic_key = 1;
      dynamic_key = key;
    } else if (key == "safety") {
      safety = utils::numeric(FLERR, val, false, lmp);
      if (!(safety > 0.0 && safety <= 1.0))
        error->all(FLERR, "peri/unsat/relax: safety {} must be in (0, 1] (the fraction of the "
                   "stable time step)", val);
      given_dynamic_key = 1;
      dynamic_key = key;
    } else if (key == "passes") {
      max_passes = utils::inumeric(FLERR, val, false, lmp);
      if (max_passes < 1)
        error->all(FLERR, "peri/unsat/relax: passes {} must be at least 1", max_passes);
    } else if (key == "ftol") {
      ftol_rel = relative_tol(key, val);
    } else if (key == "ftol/pass") {
      ftol_pass = relative_tol(key, val);
      given_pass_key = 1;
      pass_key = key;
    } else if (key == "maxiter") {
      maxiter = count(key, val);
    } else if (key == "maxeval") {
      maxeval = count(key, val);
    } else if (key == "budget") {
      budget = utils::bnumeric(FLERR, val, false, lmp);
      if (budget < 1)
        error->all(FLERR, "peri/unsat/relax: budget {} (force evaluations per load step) must "
                   "be >= 1", budget);
    } else if (key == "unconverged") {
      if (strcmp(val, "stop") == 0) stop_unconverged = 1;
      else if (strcmp(val, "continue") == 0) stop_unconverged = 0;
      else
        error->all(FLERR, "peri/unsat/relax: unconverged '{}' must be stop or continue", val);
    } else if (key == "adapt") {
      given_pass_key = 1;
      pass_key = key;
      adapt = utils::numeric(FLERR, val, false, lmp);
      if (!(adapt > 0.0) || !std::isfinite(adapt))
        error->all(FLERR, "peri/unsat/relax: adapt {} must be positive (the tolerated excess "
                   "over a bond's criterion, e.g. 0.05)", val);
      if (iarg + 3 < narg && strcmp(arg[iarg + 2], "levels") == 0) {
        adapt_levels = utils::inumeric(FLERR, arg[iarg + 3], false, lmp);
        if (adapt_levels < 0 || adapt_levels > 40)
          error->all(FLERR, "peri/unsat/relax: adapt levels {} must be in 0..40", adapt_levels);
        iarg += 2;
      }
    } else if (key == "warm") {
      warm = utils::logical(FLERR, val, false, lmp);
    } else if (key == "dmax") {
      dmax = utils::numeric(FLERR, val, false, lmp);
      if (!(dmax > 0.0)) error->all(FLERR, "peri/unsat/relax: dmax {} must be positive", dmax);
    } else if (key == "line") {
      if (strcmp(val, "quadratic") != 0 && strcmp(val, "backtrack") != 0 &&
          strcmp(val, "forcezero") != 0)
        error->all(FLERR,
                   "peri/unsat/relax: line search '{}' must be forcezero, quadratic or backtrack",
                   val);
      line = val;
    } else if (key == "verbose") {
      verbose = utils::logical(FLERR, val, false, lmp);
    } else if (key == "every") {
      every = utils::inumeric(FLERR, val, false, lmp);
      if (every < 1) error->all(FLERR, "peri/unsat/relax: every {} must be >= 1", every);
      iarg += 2;
      while (iarg < narg && !is_keyword(arg[iarg])) every_cmds.push_back(arg[iarg++]);
      if (every_cmds.empty())
        error->all(FLERR, "peri/unsat/relax: every {} needs at least one quoted command", every);
      continue;
    } else {
      error->all(FLERR,
                 "peri/unsat/relax: unknown keyword '{}'; expected mode, check, mass, safety, dstress, passes, ftol, ftol/pass, maxiter, "
                 "maxeval, budget, unconverged, adapt, warm, dmax, line, every or verbose",
                 key);
    }
    iarg += 2;
  }
  if (given_dynamic_key && !dynamic)
    error->all(FLERR, "peri/unsat/relax: keyword {} applies to mode dynamic only", dynamic_key);
  if (given_pass_key && dynamic)
    error->all(FLERR, "peri/unsat/relax: keyword {} applies to the quasi-static modes (single, "
               "staggered), not to mode dynamic", pass_key);
  if (dstress > 0.0 && adapt > 0.0)
    error->all(FLERR, "peri/unsat/relax: dstress and adapt both sub-step the load; use one");
  if (budget < 0) budget = 10 * (bigint) maxeval;
  if (ftol_pass < 0.0) ftol_pass = ftol_rel;
  if (ftol_pass < ftol_rel)
    error->all(FLERR, "peri/unsat/relax: ftol/pass {} must be >= ftol {}", ftol_pass, ftol_rel);
}

/* ----------------------------------------------------------------------
   everything the load stepping touches must exist before it touches it
------------------------------------------------------------------------- */

void RelaxPeriUnsat::check_system()
{
  if (!domain->box_exist)
    error->all(FLERR, "peri/unsat/relax: no simulation box; create or read one first");
  if (!atom->peri_flag || !atom->vfrac_flag || !atom->x0)
    error->all(FLERR,
               "peri/unsat/relax requires atom_style peri (point volumes and reference "
               "positions); the current atom style is {}",
               atom->atom_style);
  pair = PairPeriUnsat::require(lmp, "peri/unsat/relax");
  if (!pair->allocated)
    error->all(FLERR, "peri/unsat/relax: pair_style peri/unsat has no pair_coeff yet; set the "
               "material of every atom type first");
  if (atom->natoms == 0)
    error->all(FLERR, "peri/unsat/relax: the system has no atoms");
}

/* ---------------------------------------------------------------------- */

void RelaxPeriUnsat::command(int narg, char **arg)
{
  if (narg < 1) utils::missing_cmd_args(FLERR, "peri/unsat/relax", error);
  nsteps = utils::inumeric(FLERR, arg[0], false, lmp);
  if (nsteps < 0)
    error->all(FLERR, "peri/unsat/relax: number of load steps {} must be >= 0", nsteps);
  parse(narg, arg);
  check_system();
  setup_styles();
  setup_scales();
  print_header();

  tot = Totals();
  // the warm-start history holds only if the atoms are where it left them
  if (!history_matches()) {
    state->reset();
    state->accept(current_load());
  }
  for (int istep = (nsteps == 0 ? 0 : 1); istep <= nsteps; istep++)
    if (load_step(istep)) break;

  for (auto *r : ramps) r->release();
  for (auto *f : flows) f->paused = 0;
  if (dyn) {    // a later run of the user's must not integrate with it
    modify->delete_fix("PERI_UNSAT_DYNAMICS");
    dyn = nullptr;
  }
  print_summary();
}

/* ----------------------------------------------------------------------
   initialise LAMMPS once with output on (so that the styles' checks and
   warnings show before any array is read; the minimize commands run
   quietly), create the internal fixes, find the styles this command drives
------------------------------------------------------------------------- */

void RelaxPeriUnsat::setup_styles()
{
  lmp->init();
  if (!pair->fix_bonds)
    error->all(FLERR, "peri/unsat/relax: pair_style peri/unsat did not initialise its bond fix");
  state = dynamic_cast<FixPeriUnsatRelaxState *>(modify->get_fix_by_id("PERI_UNSAT_RELAX_STATE"));
  if (!state)
    state = dynamic_cast<FixPeriUnsatRelaxState *>(
        modify->add_fix("PERI_UNSAT_RELAX_STATE all PERI_UNSAT_RELAX_STATE"));

  if (dynamic) {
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
        error->all(FLERR, "peri/unsat/relax: mode dynamic integrates the atoms itself; fix {} "
                   "(style {}) integrates them too: unfix it first", f->id, f->style);
  }

  ramps.clear();
  for (auto *f : modify->get_fix_by_style("^suction/ramp$"))
    ramps.push_back(dynamic_cast<FixSuctionRamp *>(f));
  fractures.clear();
  for (auto *f : modify->get_fix_by_style("^peri/unsat/fracture$"))
    fractures.push_back(dynamic_cast<FixPeriUnsatFracture *>(f));
  frictions.clear();
  for (auto *f : modify->get_fix_by_style("^peri/unsat/friction$"))
    frictions.push_back(dynamic_cast<FixPeriUnsatFriction *>(f));
  flows.clear();
  for (auto *f : modify->get_fix_by_style("^peri/unsat/flow$"))
    flows.push_back(dynamic_cast<FixPeriUnsatFlow *>(f));
  if (flow_dt > 0.0 && flows.empty())
    error->all(FLERR, "peri/unsat/relax: flow {} needs a fix peri/unsat/flow", flow_dt);
  if (!flows.empty() && flow_dt <= 0.0)
    error->all(FLERR, "peri/unsat/relax: fix {} peri/unsat/flow is defined; give 'flow dt', the "
               "physical time of one load step", flows[0]->id);
  if (!flows.empty() && (dstress > 0.0 || adapt > 0.0))
    error->all(FLERR, "peri/unsat/relax: dstress and adapt sub-step a suction ramp; with fix "
               "peri/unsat/flow the load step is its time step 'flow dt'");
  for (auto *f : flows) f->paused = 1;    // the relaxations' own runs are not drying time
  // the flow needs the bond families and its initial field before it advances
  if (!flows.empty() && !pair->fix_bonds->built) quietly("run 0 post no");
}

/* ----------------------------------------------------------------------
   scales: mean point volume, spacing and face area, largest bulk modulus;
   the minimizer's dmax
------------------------------------------------------------------------- */

void RelaxPeriUnsat::setup_scales()
{
  double vsum = 0.0, vall;
  for (int i = 0; i < atom->nlocal; i++) vsum += atom->vfrac[i];
  MPI_Allreduce(&vsum, &vall, 1, MPI_DOUBLE, MPI_SUM, world);
  if (!(vall > 0.0))
    error->all(FLERR, "peri/unsat/relax: the system has no atoms with positive volume");
  vbar = vall / static_cast<double>(atom->natoms);
  spacing = std::cbrt(vbar);
  area = std::pow(vbar, 2.0 / 3.0);
  kmax = 0.0;
  for (int t = 1; t <= atom->ntypes; t++) kmax = MAX(kmax, pair->bulk[t]);
  if (dmax < 0.0) dmax = 0.01 * spacing;
  if (dmax > 0.5 * spacing)
    error->all(FLERR,
               "peri/unsat/relax: dmax {} exceeds half the mean point spacing {}; a trial step "
               "that large can jump over a crack",
               dmax, spacing);
  input->one(fmt::format("min_modify dmax {:.17g} norm max line {}", dmax, line));
}

void RelaxPeriUnsat::print_header()
{
  if (comm->me != 0) return;
  utils::logmesg(lmp,
                 "peri/unsat/relax: {} load steps, mode {}, at most {}{} force "
                 "evaluations per step, ftol {:g} (between passes {:g}) x {:.4g} x load, dmax "
                 "{:.4g} ({:.3g} of the "
                 "spacing), line {}, unconverged {}, warm {}{}, {} ramp(s), {} fracture fix(es)\n",
                 nsteps,
                 dynamic ? fmt::format("dynamic (bond checks every {} steps, mass {}, safety "
                                       "{:g})", check, physical_mass ? "physical" : "adr",
                                       safety)
                         : (staggered ? "staggered" : "single"),
                 dynamic ? "" : fmt::format("{} passes and ", staggered ? max_passes : 1),
                 budget,
                 ftol_rel, ftol_pass, area, dmax, dmax / spacing, line,
                 stop_unconverged ? "stop" : "continue", warm ? "yes" : "no",
                 dstress > 0.0 ? fmt::format(", sub-steps of at most {:g} in Sr*s", dstress)
                               : "",
                 ramps.size(),
                 fractures.size());
  utils::logmesg(lmp, table_header());
}

/* ----------------------------------------------------------------------
   one load step: its sub-steps, its table row, the accepted state and the
   user's every-commands; returns 1 if the load stepping stops here
------------------------------------------------------------------------- */

int RelaxPeriUnsat::load_step(int istep)
{
  Step sp;
  sp.istep = sp.kshow = istep;
  for (auto *r : ramps) {
    sp.knext.push_back((nsteps == 0) ? r->step() : MIN(r->step() + 1, r->last_step()));
    sp.kshow = sp.knext.back();
  }
  sp.t0 = sp.tnote = platform::walltime();
  for (auto *f : flows) f->advance(flow_dt);    // the drying of this load step

  if (dynamic || adapt <= 0.0 || fractures.empty() || ramps.empty() || nsteps == 0)
    equal_substeps(sp);
  else
    adaptive_substeps(sp);
  return finish_step(sp);
}

/* ----------------------------------------------------------------------
   the load at fraction t of the way to this step's: largest suction stress
   of the ramps (they set the atoms' suction only when the minimization
   starts) or, without ramps, of the atoms; the force tolerances of that load;
   then the warm start
------------------------------------------------------------------------- */

void RelaxPeriUnsat::set_load(Step &sp, double t)
{
  for (size_t n = 0; n < ramps.size(); n++) ramps[n]->set_step(sp.knext[n], t);
  sp.sigall = 0.0;
  for (auto *r : ramps) sp.sigall = MAX(sp.sigall, r->compute_vector(3));
  if (ramps.empty()) sp.sigall = current_load();
  const double fload = area * MAX(sp.sigall, 1.0e-6 * kmax);
  sp.ftol_abs = ftol_rel * fload;
  sp.ftol_loose = ftol_pass * fload;
  if (warm && state->extrapolate(sp.sigall)) tot.nwarm++;
}

/* ----------------------------------------------------------------------
   break-relax passes from a state relaxed to ftol (relaxed) or not: the
   relaxations after a break are at ftol/pass, a state that breaks nothing
   is confirmed at ftol.  Returns with st.stop != CONVERGED if a relaxation
   failed (then nothing was broken at that state).
------------------------------------------------------------------------- */

void RelaxPeriUnsat::break_relax(Step &sp, bool relaxed)
{
  MinStats &st = sp.st;
  double tol = sp.ftol_abs;
  while (true) {
    if (!relaxed) {
      relax(tol, budget - st.evals, st);
      sp.passes++;
      if (st.stop != CONVERGED) return;    // never break bonds at an unconverged state
    }
    relaxed = false;
    bigint nb = 0;
    for (auto *fr : fractures) nb += fr->evaluate(1, !staggered);
    sp.broken += nb;
    base_slip();
    if (!staggered) return;
    if (nb == 0) {
      if (tol <= sp.ftol_abs) return;
      tol = sp.ftol_abs;    // confirm the crack set at the user's tolerance
      continue;
    }
    tol = sp.ftol_loose;
    if (sp.passes >= max_passes || st.evals >= budget) {
      sp.cap = 1;
      tot.capped++;
      if (comm->me == 0)
        error->warning(FLERR,
                       "peri/unsat/relax: load step {} hit the cap of {} with bonds still "
                       "breaking; raise '{}' for an equilibrium crack set",
                       sp.kshow,
                       sp.passes >= max_passes ? fmt::format("{} break-relax passes", max_passes)
                                               : fmt::format("{} force evaluations", budget),
                       sp.passes >= max_passes ? "passes" : "budget");
      return;
    }
    progress_note(sp.tnote, [&](double now) {
      return fmt::format("load step {} still breaking after {:.0f} s: pass {}, {} bonds "
                         "broken, {} force evaluations", sp.kshow, now - sp.t0, sp.passes,
                         sp.broken, st.evals);
    });
  }
}

/* ----------------------------------------------------------------------
   equal sub-steps (one without dstress), each relaxed (passes or dynamics)
   and broken
------------------------------------------------------------------------- */

void RelaxPeriUnsat::equal_substeps(Step &sp)
{
  const int nparts = (nsteps == 0) ? 1 : stress_substeps(ramps, sp.knext);
  for (int j = 1; j <= nparts; j++) {
    const bigint before = sp.broken;
    set_load(sp, (double) j / nparts);
    if (dynamic) dynamic_relax(sp);
    else break_relax(sp, false);
    if (sp.st.stop != CONVERGED || sp.cap) break;
    sp.nsub++;
    if (nparts > 1 && comm->me == 0) {
      utils::logmesg(lmp,
                     "peri/unsat/relax:   load step {} sub-step {} of {}: suction {:.6g}, "
                     "Sr*s {:.6g}, {} bonds broken\n",
                     sp.kshow, j, nparts, ramps[0]->current_suction(),
                     ramps[0]->compute_vector(3), sp.broken - before);
      if (logfile) fflush(logfile);
    }
    if (j < nparts) state->accept(sp.sigall);
  }
}

/* ----------------------------------------------------------------------
   adaptive sub-steps: a trial load whose equilibrium puts some bond past
   1 + adapt of its criterion is halved (down to 2^-levels of the step), so
   bonds cross their threshold a few at a time
------------------------------------------------------------------------- */

void RelaxPeriUnsat::adaptive_substeps(Step &sp)
{
  MinStats &st = sp.st;
  double ta = 0.0, tb = 1.0;
  const double dtmin = std::ldexp(1.0, -adapt_levels);
  while (true) {
    set_load(sp, tb);
    relax(sp.ftol_abs, budget - st.evals, st);
    sp.passes++;
    if (st.stop != CONVERGED) break;
    double rmax = 0.0;
    for (auto *fr : fractures) rmax = MAX(rmax, fr->peek());
    if (rmax > 1.0 + adapt && tb - ta > dtmin * (1.0 + 1.0e-12)) {
      tb = 0.5 * (ta + tb);
      tot.nbisect++;
      continue;
    }
    const bigint before = sp.broken;
    break_relax(sp, true);
    if (st.stop != CONVERGED || sp.cap) break;
    sp.nsub++;
    if ((tb < 1.0 || sp.nsub > 1) && comm->me == 0)
      utils::logmesg(lmp,
                     "peri/unsat/relax:   load step {} sub-step {} at t = {:.6g}: suction "
                     "{:.6g}, Sr*s {:.6g}, {} bonds broken\n",
                     sp.kshow, sp.nsub, tb, ramps[0]->current_suction(),
                     ramps[0]->compute_vector(3), sp.broken - before);
    if (comm->me == 0 && logfile) fflush(logfile);
    if (tb >= 1.0) break;
    state->accept(sp.sigall);
    const double dt = tb - ta;
    ta = tb;
    tb = MIN(1.0, ta + 2.0 * dt);    // grow the sub-step again while bonds allow
  }
}

/* ----------------------------------------------------------------------
   the step's table row, totals, accepted state, warning, every-commands;
   1 if the load stepping stops here (unconverged stop)
------------------------------------------------------------------------- */

int RelaxPeriUnsat::finish_step(Step &sp)
{
  const MinStats &st = sp.st;
  bigint total = 0;
  for (auto *fr : fractures) total += fr->nbroken_total;
  double s_show = 0.0, sr_show = sp.sigall;
  if (!ramps.empty()) {
    s_show = ramps[0]->current_suction();
    sr_show = ramps[0]->compute_vector(3);
  } else if (!flows.empty()) {
    s_show = flows[0]->mean_suction();
  }
  std::string flag;
  if (st.stop != CONVERGED)
    flag = fmt::format("  (not converged: {})", stop_text(st.stop));
  else if (sp.cap)
    flag = "  (capped: bonds still breaking)";
  const double row[NTABLE] = {(double) sp.kshow, s_show,          sr_show,
                              (double) sp.passes, (double) sp.broken, (double) total,
                              st.fnorm,           (double) st.iters, (double) st.evals,
                              (double) sp.nsub};
  if (comm->me == 0) utils::logmesg(lmp, table_row(row) + flag + "\n");

  tot.iters += st.iters;
  tot.evals += st.evals;
  tot.broken += sp.broken;
  tot.passes += sp.passes;
  tot.nrun++;

  if (st.stop == CONVERGED) state->accept(sp.sigall);
  else state->reset();

  if (st.stop != CONVERGED) {
    tot.unconv++;
    if (comm->me == 0)
      error->warning(FLERR,
                     "peri/unsat/relax: load step {} did not reach equilibrium ({}: largest "
                     "force {:.4g} > tolerance {:.4g} after line search {}); no bond was "
                     "broken at this state{}",
                     sp.kshow, stop_text(st.stop), st.fnorm, sp.ftol_abs, st.lines_tried,
                     stop_unconverged && sp.istep < nsteps
                         ? fmt::format(", and the remaining {} load steps are not run "
                                       "(unconverged stop)",
                                       nsteps - sp.istep)
                         : "");
  }
  if (comm->me == 0) {    // progress is visible at once, also through a pipe
    if (screen) fflush(screen);
    if (logfile) fflush(logfile);
  }

  if (every > 0 && sp.kshow % every == 0)
    for (const auto &cmd : every_cmds) input->one(cmd);

  if (st.stop != CONVERGED && stop_unconverged) {
    tot.stopped_at = sp.kshow;
    return 1;
  }
  return 0;
}

void RelaxPeriUnsat::print_summary()
{
  if (!frictions.empty()) {    // collective sums, printed by rank 0
    double w = 0.0;
    bigint nsl = 0, nlayer = 0;
    for (auto *fx : frictions) {
      nlayer += (bigint) fx->compute_vector(0);
      nsl += (bigint) fx->compute_vector(1);
      w += fx->compute_vector(2);
    }
    if (comm->me == 0)
      utils::logmesg(lmp, "peri/unsat/relax: base friction: {} of {} interface points at the slip "
                     "limit, slip work {:.6g}\n", nsl, nlayer, w);
  }
  if (comm->me != 0) return;
  utils::logmesg(lmp,
                 "peri/unsat/relax: {} load steps, {} passes, {} minimizer iterations, {} force "
                 "evaluations ({:.1f} per load step), {} bonds broken, {} minimizations not "
                 "converged, {} steps at the pass cap, {} warm starts, {} bisections\n",
                 tot.nrun, tot.passes, tot.iters, tot.evals,
                 (double) tot.evals / MAX(tot.nrun, 1), tot.broken, tot.unconv, tot.capped,
                 tot.nwarm, tot.nbisect);
  if (tot.stopped_at >= 0)
    utils::logmesg(lmp, "peri/unsat/relax: stopped at load step {}: not converged\n",
                   tot.stopped_at);
}

/* ----------------------------------------------------------------------
   relax to ftol_abs with the user's line search; if that stalls above the
   tolerance, continue from the state reached with each other line search
------------------------------------------------------------------------- */

void RelaxPeriUnsat::relax(double ftol_abs, bigint evals_left, MinStats &st)
{
  std::vector<std::string> lines = {line};
  for (const char *ls : {"quadratic", "backtrack", "forcezero"})
    if (line != ls) lines.emplace_back(ls);
  st.lines_tried.clear();
  for (const auto &ls : lines) {
    if (evals_left <= 0) {
      st.stop = BUDGET;
      break;
    }
    const bigint e0 = st.evals;
    if (ls != line) input->one(fmt::format("min_modify line {}", ls));
    minimize(ftol_abs, ls, MIN((bigint) maxeval, evals_left), st);
    if (ls != line) input->one(fmt::format("min_modify line {}", line));
    evals_left -= st.evals - e0;
    st.lines_tried += st.lines_tried.empty() ? ls : ", " + ls;
    if (st.stop != STALLED) break;    // converged, or a cap another line search would hit too
  }
}

/* ----------------------------------------------------------------------
   one LAMMPS minimize, quiet unless verbose; its counts added to st and the
   reason it stopped in st.stop
------------------------------------------------------------------------- */

void RelaxPeriUnsat::minimize(double ftol_abs, const std::string &ls, bigint evalcap,
                              MinStats &st)
{
  const bigint step0 = update->ntimestep;
  const bigint eval0 = pair->neval;

  quietly(fmt::format("minimize 0.0 {:.17g} {} {}", ftol_abs, maxiter, evalcap));

  const double fn = force_norm_max();
  if (!std::isfinite(fn))
    error->all(FLERR, "peri/unsat/relax: the force norm is not finite after minimize (line "
               "search {}); the load or the material gives no finite equilibrium", ls);
  const bigint iters = update->ntimestep - step0, evals = pair->neval - eval0;
  st.iters += iters;
  st.evals += evals;
  st.fnorm = fn;
  if (fn <= ftol_abs) st.stop = CONVERGED;
  else if (iters >= maxiter) st.stop = MAXITER;
  else if (evals >= evalcap) st.stop = (evalcap < maxeval) ? BUDGET : MAXEVAL;
  else if (timer->is_timeout()) st.stop = TIMEOUT;
  else st.stop = STALLED;
}

/* ----------------------------------------------------------------------
   number of equal sub-steps (in suction) of the load step to knext such that
   none raises the suction stress of any ramp by more than dstress
------------------------------------------------------------------------- */

int RelaxPeriUnsat::stress_substeps(const std::vector<FixSuctionRamp *> &ramps,
                                    const std::vector<int> &knext)
{
  if (dstress <= 0.0 || ramps.empty()) return 1;
  const int MAXPARTS = 4096;
  auto rise = [&](int parts) {    // largest rise of S_r s of any ramp over one of the parts
    double worst = 0.0;
    for (size_t n = 0; n < ramps.size(); n++) {
      ramps[n]->set_step(knext[n], 0.0);
      double prev = ramps[n]->compute_vector(3);
      for (int j = 1; j <= parts; j++) {
        ramps[n]->set_step(knext[n], (double) j / parts);
        const double cur = ramps[n]->compute_vector(3);
        worst = MAX(worst, std::fabs(cur - prev));
        prev = cur;
      }
    }
    return worst;
  };
  // the fewest parts that keep every rise within dstress (the rise falls as the
  // parts get more): bracket by doubling, then bisect
  auto ok = [&](int parts) { return rise(parts) <= dstress * (1.0 + 1.0e-12); };
  int lo = 0, hi = MAX(1, (int) std::ceil(rise(1) / dstress - 1.0e-12));
  while (!ok(hi)) {
    lo = hi;
    if (hi >= MAXPARTS) return MAXPARTS;
    hi = MIN(MAXPARTS, 2 * hi);
  }
  while (hi - lo > 1) {
    const int mid = (lo + hi) / 2;
    if (ok(mid)) hi = mid;
    else lo = mid;
  }
  return hi;
}

/* ----------------------------------------------------------------------
   mode dynamic: damped dynamics from the current positions (a fresh start of
   the motion), bonds checked every 'check' steps and broken when past their
   criterion, until a settled state (largest force and largest motion force
   below the tolerance) breaks no bond, or the budget is spent
------------------------------------------------------------------------- */

void RelaxPeriUnsat::dynamic_relax(Step &sp)
{
  const double ftol_abs = sp.ftol_abs;
  MinStats &st = sp.st;
  bigint &broken = sp.broken;
  int &passes = sp.passes;
  const bigint step0 = update->ntimestep, eval0 = pair->neval;
  const double t0 = platform::walltime();
  double tnote = t0;
  int first = 1;
  st.stop = CONVERGED;
  st.lines_tried = "none (dynamics)";
  while (true) {
    const bigint used = st.evals + (pair->neval - eval0);
    if (used >= budget) {
      st.stop = BUDGET;
      break;
    }
    run_dynamics((int) MIN((bigint) check, budget - used), first);
    first = 0;
    if (timed_out()) {
      st.stop = TIMEOUT;
      break;
    }
    st.fnorm = force_norm_max();
    if (!std::isfinite(st.fnorm))
      error->all(FLERR, "peri/unsat/relax: the force norm is not finite in mode dynamic; the "
                 "load or the material gives no finite equilibrium");
    const bool settled = st.fnorm <= ftol_abs && dyn->motion_force() <= ftol_abs;
    bigint nb = 0;
    for (auto *fr : fractures) nb += fr->evaluate(1, 1);
    passes++;
    if (nb > 0) {
      broken += nb;
      dyn->update_mass(1);
    } else if (settled) {
      base_slip();
      break;
    }
    progress_note(tnote, [&](double now) {
      return fmt::format("dynamics after {:.0f} s: {} steps, {} bonds broken, largest force "
                         "{:.4g} (tolerance {:.4g})", now - t0, update->ntimestep - step0,
                         broken, st.fnorm, ftol_abs);
    });
  }
  st.iters += update->ntimestep - step0;
  st.evals += pair->neval - eval0;
}

/* ----------------------------------------------------------------------
   a progress line within a long load step, at most every progress_every
   seconds (text(now) makes it), flushed at once
------------------------------------------------------------------------- */

void RelaxPeriUnsat::progress_note(double &tlast, const std::function<std::string(double)> &text)
{
  const double now = platform::walltime();
  if (now - tlast <= progress_every || comm->me != 0) return;
  tlast = now;
  utils::logmesg(lmp, "peri/unsat/relax:   {}\n", text(now));
  if (screen) fflush(screen);
  if (logfile) fflush(logfile);
}

/* ----------------------------------------------------------------------
   1 once LAMMPS' `timer timeout` has expired (then LAMMPS skips further
   runs): a run checks it only every `timer every` steps of its own, which the
   short runs of mode dynamic may never reach.  Rank 0 decides.
------------------------------------------------------------------------- */

int RelaxPeriUnsat::timed_out()
{
  if (!timer->has_timeout()) return 0;
  int out = timer->is_timeout() || timer->get_timeout_remain() <= 0.0;
  MPI_Bcast(&out, 1, MPI_INT, 0, world);
  if (out) timer->force_timeout();
  return out;
}

/* ----------------------------------------------------------------------
   nsteps of LAMMPS' run with the dynamics fix, quiet unless verbose; pre
   sets the run up (forces of the start state, a fresh start of the motion)
------------------------------------------------------------------------- */

void RelaxPeriUnsat::run_dynamics(int nsteps, int pre)
{
  quietly(fmt::format("run {} pre {} post no", nsteps, pre ? "yes" : "no"));
}

/* ----------------------------------------------------------------------
   one LAMMPS command with its output suppressed unless verbose; an error in
   it is shown and passed on
------------------------------------------------------------------------- */

void RelaxPeriUnsat::quietly(const std::string &cmd)
{
  FILE *scr = lmp->screen, *log = lmp->logfile;
  if (!verbose) lmp->screen = lmp->logfile = nullptr;
  try {
    input->one(cmd);
  } catch (LAMMPSException &e) {
    lmp->screen = scr;
    lmp->logfile = log;
    if (!verbose && comm->me == 0) utils::logmesg(lmp, "peri/unsat/relax: {}\n", e.what());
    throw;
  }
  lmp->screen = scr;
  lmp->logfile = log;
}

/* ---------------------------------------------------------------------- */

double RelaxPeriUnsat::force_norm_max()
{
  double **f = atom->f;
  double m = 0.0, all;
  for (int i = 0; i < atom->nlocal; i++) {
    const double f2 = f[i][0] * f[i][0] + f[i][1] * f[i][1] + f[i][2] * f[i][2];
    if (!std::isfinite(f2)) m = INFINITY;
    else if (f2 > m) m = f2;
  }
  MPI_Allreduce(&m, &all, 1, MPI_DOUBLE, MPI_MAX, world);
  return std::sqrt(all);
}

/* ----------------------------------------------------------------------
   largest suction stress S_r(s) s carried by any atom now
------------------------------------------------------------------------- */

double RelaxPeriUnsat::current_load()
{
  const double *suction = pair->fix_suction->suction;
  double sig = 0.0, all;
  for (int i = 0; i < atom->nlocal; i++)
    sig = MAX(sig, pair->suction_stress(atom->type[i], suction[i]));
  MPI_Allreduce(&sig, &all, 1, MPI_DOUBLE, MPI_MAX, world);
  return all;
}

/* ----------------------------------------------------------------------
   1 if the warm-start history has states and every atom sits exactly at
   the last accepted position (nothing moved them since)
------------------------------------------------------------------------- */

int RelaxPeriUnsat::history_matches()
{
  if (state->nstates == 0) return 0;
  int bad = 0, all;
  double **x = atom->x;
  for (int i = 0; i < atom->nlocal && !bad; i++)
    for (int k = 0; k < 3; k++)
      if (x[i][k] != state->last_position(i)[k]) bad = 1;
  MPI_Allreduce(&bad, &all, 1, MPI_INT, MPI_MAX, world);
  return !all;
}

/* ----------------------------------------------------------------------
   commit the slip of the frictional bases at an accepted state (the forces
   there are unchanged by it).  Collective.
------------------------------------------------------------------------- */

void RelaxPeriUnsat::base_slip()
{
  for (auto *fx : frictions) fx->commit();
}
