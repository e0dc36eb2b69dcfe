/* ----------------------------------------------------------------------
   peri-unsat: command peri/unsat/relax

   peri/unsat/relax N keyword value ...
     N       load steps to run (0: relax and break at the current load only)
     mode    staggered | single       break-relax until no bond breaks, or one pass
     passes  P                        cap on break-relax passes per load step (1000)
     ftol    f                        force tolerance relative to the load (1e-6):
                                      max_i |F_i| < f * Vbar^(2/3) * max(S_r s, 1e-6 K)
     maxiter M, maxeval M             per minimize (20000, 50000)
     dmax    d                        min_modify dmax (default 1% of Vbar^(1/3))
     line    forcezero|quadratic|backtrack   min_modify line (forcezero)
     every   M "cmd" ["cmd" ...]      run commands after every M-th load step
     verbose yes | no                 show the output of every minimize (no)

   The solver is LAMMPS' minimize with the user's min_style (cg by default)
   this command sets etol = 0, ftol, dmax, norm max and the line search.
------------------------------------------------------------------------- */

#include "relax_peri_unsat.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "exceptions.h"
#include "fix_peri_unsat_bonds.h"
#include "fix_peri_unsat_fracture.h"
#include "fix_suction_ramp.h"
#include "force.h"
#include "input.h"
#include "lammps.h"
#include "modify.h"
#include "pair_peri_unsat.h"
#include "update.h"

#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;

/* ---------------------------------------------------------------------- */

void RelaxPeriUnsat::command(int narg, char **arg)
{
  if (narg < 1) utils::missing_cmd_args(FLERR, "peri/unsat/relax", error);
  if (!domain->box_exist)
    error->all(FLERR, "peri/unsat/relax: no simulation box; create or read one first");
  auto *pair = dynamic_cast<PairPeriUnsat *>(force->pair_match("peri/unsat", 1));
  if (!pair)
    error->all(FLERR, "peri/unsat/relax requires pair_style peri/unsat; the current pair style "
               "is {}",
               force->pair_style ? force->pair_style : "none");

  const int nsteps = utils::inumeric(FLERR, arg[0], false, lmp);
  if (nsteps < 0)
    error->all(FLERR, "peri/unsat/relax: number of load steps {} must be >= 0", nsteps);

  int iarg = 1;
  while (iarg < narg) {
    const std::string key = arg[iarg];
    if (iarg + 2 > narg) utils::missing_cmd_args(FLERR, "peri/unsat/relax " + key, error);
    const char *val = arg[iarg + 1];
    if (key == "mode") {
      if (strcmp(val, "staggered") == 0) staggered = 1;
      else if (strcmp(val, "single") == 0) staggered = 0;
      else
        error->all(FLERR, "peri/unsat/relax: mode '{}' must be staggered or single", val);
    } else if (key == "passes") {
      max_passes = utils::inumeric(FLERR, val, false, lmp);
      if (max_passes < 1)
        error->all(FLERR, "peri/unsat/relax: passes {} must be at least 1", max_passes);
    } else if (key == "ftol") {
      ftol_rel = utils::numeric(FLERR, val, false, lmp);
      if (!(ftol_rel > 0.0))
        error->all(FLERR, "peri/unsat/relax: relative ftol {} must be positive", ftol_rel);
    } else if (key == "maxiter") {
      maxiter = utils::inumeric(FLERR, val, false, lmp);
      if (maxiter < 1) error->all(FLERR, "peri/unsat/relax: maxiter {} must be >= 1", maxiter);
    } else if (key == "maxeval") {
      maxeval = utils::inumeric(FLERR, val, false, lmp);
      if (maxeval < 1) error->all(FLERR, "peri/unsat/relax: maxeval {} must be >= 1", maxeval);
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
      while (iarg < narg) {
        const std::string word = arg[iarg];
        if (word == "mode" || word == "passes" || word == "ftol" || word == "maxiter" ||
            word == "maxeval" || word == "dmax" || word == "verbose" || word == "every" ||
            word == "line")
          break;
        every_cmds.push_back(word);
        iarg++;
      }
      if (every_cmds.empty())
        error->all(FLERR, "peri/unsat/relax: every {} needs at least one quoted command", every);
      continue;
    } else {
      error->all(FLERR,
                 "peri/unsat/relax: unknown keyword '{}'; expected mode, passes, ftol, maxiter, "
                 "maxeval, dmax, line, every or verbose",
                 key);
    }
    iarg += 2;
  }

  // the styles this command drives

  std::vector<FixSuctionRamp *> ramps;
  for (auto *f : modify->get_fix_by_style("^suction/ramp$"))
    ramps.push_back(dynamic_cast<FixSuctionRamp *>(f));
  std::vector<FixPeriUnsatFracture *> fractures;
  for (auto *f : modify->get_fix_by_style("^peri/unsat/fracture$"))
    fractures.push_back(dynamic_cast<FixPeriUnsatFracture *>(f));

  // scales: mean point volume and spacing, largest bulk modulus

  double vsum = 0.0, vall;
  for (int i = 0; i < atom->nlocal; i++) vsum += atom->vfrac[i];
  MPI_Allreduce(&vsum, &vall, 1, MPI_DOUBLE, MPI_SUM, world);
  if (atom->natoms == 0 || !(vall > 0.0))
    error->all(FLERR, "peri/unsat/relax: the system has no atoms with positive volume");
  const double vbar = vall / static_cast<double>(atom->natoms);
  const double spacing = std::cbrt(vbar);
  double kmax = 0.0;
  for (int t = 1; t <= atom->ntypes; t++) kmax = MAX(kmax, pair->bulk[t]);
  if (dmax < 0.0) dmax = 0.01 * spacing;
  if (dmax > 0.5 * spacing)
    error->all(FLERR,
               "peri/unsat/relax: dmax {} exceeds half the mean point spacing {}; a trial step "
               "that large can jump over a crack",
               dmax, spacing);

  input->one(fmt::format("min_modify dmax {:.17g} norm max line {}", dmax, line));
  // initialise once with output on, so that warnings of the styles' init()
  // are shown; the minimize commands below run quietly
  lmp->init();

  if (comm->me == 0) {
    utils::logmesg(lmp,
                   "peri/unsat/relax: {} load steps, mode {}, at most {} passes per step, "
                   "ftol {:g} x {:.4g} x load, dmax {:.4g} ({:.3g} of the spacing), line {}, "
                   "{} ramp(s), {} fracture fix(es)\n",
                   nsteps, staggered ? "staggered" : "single", staggered ? max_passes : 1,
                   ftol_rel, std::pow(vbar, 2.0 / 3.0), dmax, dmax / spacing, line, ramps.size(),
                   fractures.size());
    utils::logmesg(lmp,
                   "{:>8} {:>12} {:>12} {:>6} {:>7} {:>9} {:>10} {:>8} {:>8}\n", "step",
                   "suction", "Sr*s", "passes", "broken", "total", "fnorm", "iters", "fevals");
  }

  bigint sum_iters = 0, sum_evals = 0, sum_broken = 0;
  int sum_passes = 0, sum_unconv = 0, capped = 0;

  for (int istep = (nsteps == 0 ? 0 : 1); istep <= nsteps; istep++) {
    int kshow = istep;
    for (auto *r : ramps) {
      const int k = (nsteps == 0) ? r->step() : MIN(r->step() + 1, r->last_step());
      r->set_step(k);
      kshow = k;
    }

    // the load: largest suction stress of the ramps and of the atoms
    double sig = 0.0;
    for (auto *r : ramps) sig = MAX(sig, r->compute_vector(3));
    const double *suction = pair->fix_bonds ? pair->fix_bonds->suction : nullptr;
    if (suction)
      for (int i = 0; i < atom->nlocal; i++)
        sig = MAX(sig, pair->saturation(atom->type[i], suction[i]) * suction[i]);
    double sigall;
    MPI_Allreduce(&sig, &sigall, 1, MPI_DOUBLE, MPI_MAX, world);
    const double fload = std::pow(vbar, 2.0 / 3.0) * MAX(sigall, 1.0e-6 * kmax);
    const double ftol_abs = ftol_rel * fload;

    MinStats st;
    int passes = 0;
    bigint broken = 0;
    while (true) {
      minimize(ftol_abs, st);
      passes++;
      bigint nb = 0;
      for (auto *fr : fractures) nb += fr->evaluate(1, !staggered);
      broken += nb;
      if (nb == 0 || !staggered) break;
      if (passes >= max_passes) {
        capped++;
        if (comm->me == 0)
          error->warning(FLERR,
                         "peri/unsat/relax: load step {} hit the cap of {} break-relax passes "
                         "with bonds still breaking; raise 'passes' for an equilibrium crack set",
                         kshow, max_passes);
        break;
      }
    }

    bigint total = 0;
    for (auto *fr : fractures) total += fr->nbroken_total;
    double s_show = 0.0, sr_show = sigall;
    if (!ramps.empty()) {
      s_show = ramps[0]->current_suction();
      sr_show = ramps[0]->compute_vector(3);
    }
    if (comm->me == 0)
      utils::logmesg(lmp, "{:>8} {:>12.6g} {:>12.6g} {:>6} {:>7} {:>9} {:>10.3e} {:>8} {:>8}{}\n",
                     kshow, s_show, sr_show, passes, broken, total, st.fnorm, st.iters, st.evals,
                     st.unconverged ? "  (not converged)" : "");
    if (comm->me == 0) {    // progress is visible at once, also through a pipe
      if (screen) fflush(screen);
      if (logfile) fflush(logfile);
    }

    sum_iters += st.iters;
    sum_evals += st.evals;
    sum_broken += broken;
    sum_passes += passes;
    sum_unconv += st.unconverged;

    if (every > 0 && kshow % every == 0)
      for (const auto &cmd : every_cmds) input->one(cmd);
  }

  for (auto *r : ramps) r->release();

  const int nrun = MAX(nsteps, 1);
  if (comm->me == 0)
    utils::logmesg(lmp,
                   "peri/unsat/relax: {} load steps, {} passes, {} minimizer iterations, {} force "
                   "evaluations ({:.1f} per load step), {} bonds broken, {} minimizations not "
                   "converged, {} steps at the pass cap\n",
                   nrun, sum_passes, sum_iters, sum_evals, (double) sum_evals / nrun, sum_broken,
                   sum_unconv, capped);
}

/* ----------------------------------------------------------------------
   one LAMMPS minimize, quiet unless verbose; its counts added to st
------------------------------------------------------------------------- */

void RelaxPeriUnsat::minimize(double ftol_abs, MinStats &st)
{
  auto *pair = dynamic_cast<PairPeriUnsat *>(force->pair_match("peri/unsat", 1));
  const bigint step0 = update->ntimestep;
  const bigint eval0 = pair->neval;

  FILE *scr = lmp->screen, *log = lmp->logfile;
  if (!verbose) lmp->screen = lmp->logfile = nullptr;
  try {
    input->one(fmt::format("minimize 0.0 {:.17g} {} {}", ftol_abs, maxiter, maxeval));
  } catch (LAMMPSException &e) {
    lmp->screen = scr;
    lmp->logfile = log;
    if (!verbose && comm->me == 0) utils::logmesg(lmp, "peri/unsat/relax: {}\n", e.what());
    throw;
  }
  lmp->screen = scr;
  lmp->logfile = log;

  const double fn = force_norm_max();
  if (!std::isfinite(fn))
    error->all(FLERR, "peri/unsat/relax: the force norm is not finite after minimize");
  st.iters += update->ntimestep - step0;
  st.evals += pair->neval - eval0;
  st.fnorm = fn;
  if (fn > ftol_abs) st.unconverged++;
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
