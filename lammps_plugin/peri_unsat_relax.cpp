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
     damp    d                        dynamic: damping as a share of 2 omega (1)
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

   The quasi-static modes (staggered, single) relax with LAMMPS' minimize and
   the user's min_style (cg by default); this command sets etol = 0, ftol,
   dmax, norm max and the line search.  They break bonds only at converged
   states: a relaxation that stops above the tolerance is retried with the
   other line searches, and if it still fails no bond is broken at that state
   and the step is reported as not converged, with the reason.  Mode dynamic
   checks and breaks bonds during its damped run, every 'check' steps, and
   accepts a load step at a settled state that breaks no bond.
   The modes are strategy classes (peri_unsat_relax_modes.cpp); the loads,
   breaking and accepting fixes are found by their roles
   (peri_unsat_stepping.h).
------------------------------------------------------------------------- */

#include "peri_unsat_relax.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "exceptions.h"
#include "fix_peri_unsat_bonds.h"
#include "fix_peri_unsat_relax_state.h"
#include "fix_peri_unsat_suction.h"
#include "force.h"
#include "input.h"
#include "lammps.h"
#include "modify.h"
#include "pair_peri_unsat.h"
#include "peri_unsat_keywords.h"
#include "peri_unsat_relax_modes.h"
#include "peri_unsat_stepping.h"
#include "timer.h"
#include "update.h"

#include <algorithm>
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

RelaxPeriUnsat::RelaxPeriUnsat(LAMMPS *lmp) : Command(lmp) {}

RelaxPeriUnsat::~RelaxPeriUnsat() = default;

/* ----------------------------------------------------------------------
   the common keywords here; the others belong to the modes, which parse
   their own (every mode is asked; a keyword of another mode than the chosen
   one is an error naming the modes it applies to)
------------------------------------------------------------------------- */

void RelaxPeriUnsat::parse(int narg, char **arg)
{
  // the keywords with one value, read by one table (peri_unsat_keywords.h)
  using K = PeriUnsatKeywords::Keyword;
  using namespace PeriUnsatKeywords;
  const std::vector<K> ONE_VALUE = {
      {"flow", K::REAL, &flow_dt, positive,
       "flow {} must be positive (the physical time of one load step, time units)", {}},
      {"dstress", K::REAL, &dstress, positive,
       "dstress {} must be positive (the largest rise of the suction stress S_r s per "
       "sub-step, pressure units)", {}},
      {"passes", K::INT, &max_passes, at_least_one, "passes {} must be at least 1", {}},
      {"ftol", K::REAL, &ftol_rel, positive, "relative ftol {} must be positive and finite", {}},
      {"maxiter", K::INT, &maxiter, at_least_one, "maxiter {} must be >= 1", {}},
      {"maxeval", K::INT, &maxeval, at_least_one, "maxeval {} must be >= 1", {}},
      {"budget", K::BIGINT, &budget, at_least_one,
       "budget {} (force evaluations per load step) must be >= 1", {}},
      {"unconverged", K::WORD, &stop_unconverged, nullptr,
       "unconverged '{}' must be stop or continue", {"continue", "stop"}},
      {"warm", K::LOGICAL, &warm, nullptr, "", {}},
      {"dmax", K::REAL, &dmax, positive, "dmax {} must be positive", {}},
      {"line", K::NAME, &line, nullptr,
       "line search '{}' must be forcezero, quadratic or backtrack",
       {"forcezero", "quadratic", "backtrack"}},
      {"verbose", K::LOGICAL, &verbose, nullptr, "", {}}};
  // every keyword of the command that is not a mode's own
  std::vector<std::string> COMMON = {"mode", "every"};
  for (const auto &k : ONE_VALUE) COMMON.emplace_back(k.key);
  std::vector<std::unique_ptr<RelaxMode>> modes;
  for (const auto &n : RelaxMode::names()) modes.push_back(RelaxMode::create(n, lmp, *this));
  auto owners = [&](const std::string &w) {
    std::vector<RelaxMode *> o;
    for (auto &m : modes) {
      const auto k = m->keywords();
      if (std::find(k.begin(), k.end(), w) != k.end()) o.push_back(m.get());
    }
    return o;
  };
  auto is_keyword = [&](const std::string &w) {
    return std::find(COMMON.begin(), COMMON.end(), w) != COMMON.end() || !owners(w).empty();
  };
  auto one_of = [](const std::vector<std::string> &words) {
    std::string text;
    for (size_t n = 0; n < words.size(); n++)
      text += (n == 0 ? "" : (n + 1 == words.size() ? " or " : ", ")) + words[n];
    return text;
  };
  std::string chosen = "staggered";
  struct Given {
    std::string key;
    std::vector<std::string> names;
    std::string kind;    // the owners' kind if they share one
  };
  std::vector<Given> given;    // mode keywords, checked against the chosen mode below
  int iarg = 1;
  while (iarg < narg) {
    const std::string key = arg[iarg];
    if (iarg + 2 > narg) utils::missing_cmd_args(FLERR, "peri/unsat/relax " + key, error);
    const char *val = arg[iarg + 1];
    if (key == "mode") {
      if (!RelaxMode::create(val, lmp, *this))
        error->all(FLERR, "peri/unsat/relax: mode '{}' must be {}", val,
                   one_of(RelaxMode::names()));
      chosen = val;
    } else if (const int used = parse_keyword(lmp, "peri/unsat/relax", ONE_VALUE, narg, arg,
                                              iarg)) {
      iarg += used;
      continue;
    } else if (key == "every") {
      every = utils::inumeric(FLERR, val, false, lmp);
      if (every < 1) error->all(FLERR, "peri/unsat/relax: every {} must be >= 1", every);
      iarg += 2;
      while (iarg < narg && !is_keyword(arg[iarg])) every_cmds.push_back(arg[iarg++]);
      if (every_cmds.empty())
        error->all(FLERR, "peri/unsat/relax: every {} needs at least one quoted command", every);
      continue;
    } else {
      const auto own = owners(key);
      if (own.empty()) {
        std::vector<std::string> all = COMMON;
        for (auto &m : modes)
          for (const auto &k : m->keywords())
            if (std::find(all.begin(), all.end(), k) == all.end()) all.push_back(k);
        error->all(FLERR, "peri/unsat/relax: unknown keyword '{}'; expected {}", key,
                   one_of(all));
      }
      Given g{key, {}, own[0]->kind()};
      int used = 2;
      for (auto *m : own) {
        used = m->keyword(narg, arg, iarg);
        g.names.emplace_back(m->name());
        if (g.kind != m->kind()) g.kind.clear();
      }
      given.push_back(g);
      iarg += used;
      continue;
    }
    iarg += 2;
  }
  for (auto &m : modes)
    if (chosen == m->name()) mode = std::move(m);
  for (const auto &g : given) {
    if (std::find(g.names.begin(), g.names.end(), chosen) != g.names.end()) continue;
    std::string names;
    for (const auto &n : g.names) names += (names.empty() ? "" : ", ") + n;
    if (g.names.size() == 1)
      error->all(FLERR, "peri/unsat/relax: keyword {} applies to mode {} only", g.key, names);
    error->all(FLERR, "peri/unsat/relax: keyword {} applies to the {}modes ({}), not to mode {}",
               g.key, g.kind.empty() ? "" : g.kind + " ", names, chosen);
  }
  if (budget < 0) budget = 10 * (bigint) maxeval;
  mode->check();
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

  for (auto *l : loads) l->release();
  mode->finish();
  print_summary();
}

/* ----------------------------------------------------------------------
   initialise LAMMPS once with output on (so that the styles' checks and
   warnings show before any array is read; the minimize commands run
   quietly), create the internal fixes, find the styles this command drives
------------------------------------------------------------------------- */

void RelaxPeriUnsat::setup_styles()
{
  // created before the first init after a read_restart, which discards the
  // restart file's fix data that no fix has claimed by then
  state = dynamic_cast<FixPeriUnsatRelaxState *>(modify->get_fix_by_id("PERI_UNSAT_RELAX_STATE"));
  if (!state)
    state = dynamic_cast<FixPeriUnsatRelaxState *>(
        modify->add_fix("PERI_UNSAT_RELAX_STATE all PERI_UNSAT_RELAX_STATE"));
  lmp->init();
  if (!pair->fix_bonds)
    error->all(FLERR, "peri/unsat/relax: pair_style peri/unsat did not initialise its bond fix");
  mode->setup();

  loads.clear();
  breakers.clear();
  accepting.clear();
  for (auto *f : modify->get_fix_list()) {
    if (auto *l = dynamic_cast<PeriUnsatLoad *>(f)) loads.push_back(l);
    if (auto *b = dynamic_cast<PeriUnsatBreaking *>(f)) breakers.push_back(b);
    if (auto *a = dynamic_cast<PeriUnsatAccepting *>(f)) accepting.push_back(a);
  }
  const PeriUnsatLoad *timed = nullptr;
  for (auto *l : loads)
    if (l->time_driven() && !timed) timed = l;
  if (flow_dt > 0.0 && !timed)
    error->all(FLERR, "peri/unsat/relax: flow {} needs a fix peri/unsat/flow", flow_dt);
  if (timed && flow_dt <= 0.0)
    error->all(FLERR, "peri/unsat/relax: fix {} peri/unsat/flow is defined; give 'flow dt', the "
               "physical time of one load step", timed->load_id());
  if (dstress > 0.0 && !can_substep())
    error->all(FLERR, "peri/unsat/relax: dstress sub-steps a suction ramp; with a load that "
               "advances in time (fix peri/unsat/flow) the load step is its time step 'flow dt'");
  for (auto *l : loads) l->hold();
  // a time-driven load needs the bond families and its initial field before it advances
  if (timed && !pair->fix_bonds->built) quietly("run 0 post no");
}

bool RelaxPeriUnsat::can_substep() const
{
  for (const auto *l : loads)
    if (!l->substeps()) return false;
  return true;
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
                 "peri/unsat/relax: {} load steps, {} {} force evaluations per step, ftol {:g} x "
                 "{:.4g} x load, dmax {:.4g} ({:.3g} of the spacing), line {}, unconverged {}, "
                 "warm {}{}, {} load(s), {} fracture fix(es)\n",
                 nsteps, mode->header(), budget, ftol_rel, area, dmax, dmax / spacing, line,
                 stop_unconverged ? "stop" : "continue", warm ? "yes" : "no",
                 dstress > 0.0 ? fmt::format(", sub-steps of at most {:g} in Sr*s", dstress)
                               : "",
                 loads.size(), breakers.size());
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
  sp.t0 = sp.tnote = platform::walltime();
  for (auto *l : loads) {    // the drying of this load step
    const int k = l->begin_step(istep, nsteps, flow_dt);
    if (k >= 0) sp.kshow = k;
  }
  mode->load_step(sp);
  return finish_step(sp);
}

/* ----------------------------------------------------------------------
   the load at fraction t of the way to this step's: the largest suction
   stress of the loads (a ramp sets the atoms' suction only when the
   minimization starts) or, without loads, of the atoms; the force
   tolerance of that load; then the warm start
------------------------------------------------------------------------- */

void RelaxPeriUnsat::set_load(Step &sp, double t)
{
  for (auto *l : loads) l->set_fraction(t);
  sp.sigall = 0.0;
  for (auto *l : loads) sp.sigall = MAX(sp.sigall, l->load_stress());
  if (loads.empty()) sp.sigall = current_load();
  sp.fload = area * MAX(sp.sigall, 1.0e-6 * kmax);
  sp.ftol_abs = ftol_rel * sp.fload;
  if (!warm) return;
  // points without an intact bond in the current bond set (bonds may have
  // broken since the last force evaluation) are not moved; read from the bond
  // store, which needs no ghost atoms (there are none yet after a read_restart)
  if (state->extrapolate(sp.sigall, pair->fix_bonds->built ? pair->fix_bonds : nullptr))
    tot.nwarm++;
}

void RelaxPeriUnsat::state_accept(const Step &sp)
{
  state->accept(sp.sigall);
}

/* ----------------------------------------------------------------------
   equal sub-steps (one without dstress), each settled by the mode
------------------------------------------------------------------------- */

void RelaxPeriUnsat::equal_substeps(Step &sp, const std::function<void(Step &)> &settle)
{
  const int nparts = (nsteps == 0) ? 1 : stress_substeps();
  for (int j = 1; j <= nparts; j++) {
    const bigint before = sp.broken;
    set_load(sp, (double) j / nparts);
    settle(sp);
    if (sp.st.stop != CONVERGED || sp.cap) break;
    sp.nsub++;
    if (nparts > 1) sub_step_note(sp, fmt::format("{} of {}", j, nparts), sp.broken - before);
    if (j < nparts) state->accept(sp.sigall);
  }
}

/* ----------------------------------------------------------------------
   a line for a finished sub-step (collective; rank 0 prints)
------------------------------------------------------------------------- */

void RelaxPeriUnsat::sub_step_note(const Step &sp, const std::string &which, bigint broken)
{
  const double s = loads.empty() ? 0.0 : loads[0]->shown_suction();
  const double sr = loads.empty() ? sp.sigall : loads[0]->load_stress();
  if (comm->me != 0) return;
  utils::logmesg(lmp, "peri/unsat/relax:   load step {} sub-step {}: suction {:.6g}, Sr*s "
                 "{:.6g}, {} bonds broken\n", sp.kshow, which, s, sr, broken);
  if (logfile) fflush(logfile);
}

/* ----------------------------------------------------------------------
   the breaking and accepting fixes at the current state (collective)
------------------------------------------------------------------------- */

bigint RelaxPeriUnsat::break_bonds(int all_at_once, int screen, int current)
{
  bigint nb = 0;
  for (auto *b : breakers) nb += b->evaluate(1, all_at_once, screen, current);
  return nb;
}

double RelaxPeriUnsat::peek_bonds()
{
  double rmax = 0.0;
  for (auto *b : breakers) rmax = MAX(rmax, b->peek());
  return rmax;
}

void RelaxPeriUnsat::commit_accepted()
{
  for (auto *a : accepting) a->commit();
}

/* ----------------------------------------------------------------------
   the step's table row, totals, accepted state, warning, every-commands;
   1 if the load stepping stops here (unconverged stop)
------------------------------------------------------------------------- */

int RelaxPeriUnsat::finish_step(Step &sp)
{
  const MinStats &st = sp.st;
  bigint total = 0;
  for (auto *b : breakers) total += b->broken_total();
  const double s_show = loads.empty() ? 0.0 : loads[0]->shown_suction();
  const double sr_show = loads.empty() ? sp.sigall : loads[0]->load_stress();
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
  for (auto *a : accepting) {    // collective, printed by rank 0
    const std::string text = a->summary();
    if (comm->me == 0 && !text.empty()) utils::logmesg(lmp, "peri/unsat/relax: {}\n", text);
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
   number of equal sub-steps (fractions of the load step) such that none
   raises the suction stress of any load by more than dstress
------------------------------------------------------------------------- */

int RelaxPeriUnsat::stress_substeps()
{
  if (dstress <= 0.0 || loads.empty()) return 1;
  const int MAXPARTS = 4096;
  auto rise = [&](int parts) {    // largest rise of S_r s of any load over one of the parts
    double worst = 0.0;
    for (auto *l : loads) {
      l->set_fraction(0.0);
      double prev = l->load_stress();
      for (int j = 1; j <= parts; j++) {
        l->set_fraction((double) j / parts);
        const double cur = l->load_stress();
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
    sig = MAX(sig, pair->isotropic_stress(atom->type[i], suction[i]));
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
