/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: fix peri/unsat/friction, a frictional (sliding) base.

     fix ID group peri/unsat/friction base Z0 layer d stiffness kt
         cohesion c [friction mu] [normal sn] [normal_stiffness kn]

   The points of the group whose reference height lies within d above the
   base plane z = Z0 carry the base's tangential traction: each stands for
   the base area A_i = V_i / d (so the areas of a layer of thickness d add up
   to its footprint), with an elastic-perfectly-plastic interface of shear
   stiffness kt (pressure per length) and shear strength tau = c + mu sn:
       k_i = kt A_i,  cap_i = tau A_i,  e_i = u_i - s_i,
       f_i = -k_i e_i            if k_i |e_i| <= cap_i (sticking)
       f_i = -cap_i e_i / |e_i|  otherwise (sliding),
   where u_i is the in-plane (x, y) displacement from the reference position
   x0 and s_i the committed slip.  This traction is the gradient of a convex
   potential (quadratic, then linear in |e_i|: the incremental energy of the
   plastic slip, backward Euler), so minimizers and the damped dynamics find
   the equilibrium of a load step with the slip in it in one relaxation;
   commit(), called by peri/unsat/relax at every accepted state, moves s_i so
   that the sliding points keep their traction.  The normal direction is the
   pair style's contact, or with normal_stiffness kn > 0 also an adhesive
   bilateral spring kn A_i to the reference height (unbreakable); the
   traction acts whether or not a point has lifted off.  The energy is part of the potential
   energy (fix_modify energy yes by default).  Slip migrates with atoms and is
   written to restart files.
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_FIX_FRICTION_H
#define PERI_UNSAT_FIX_FRICTION_H

#include "fix_peri_unsat_peratom.h"
#include "peri_unsat_stepping.h"

namespace LAMMPS_NS {

class FixPeriUnsatFriction : public FixPeriUnsatPerAtom, public PeriUnsatAccepting {
 public:
  FixPeriUnsatFriction(class LAMMPS *, int, char **);
  int setmask() override;
  void init() override;
  void setup(int) override;
  void min_setup(int) override;
  void post_force(int) override;
  void min_post_force(int) override;
  double compute_scalar() override;
  double compute_vector(int) override;

  void write_restart(FILE *) override;
  void restart(char *) override;

  // commit the slip of the current (accepted) state: every point beyond its
  // elastic limit keeps its traction and moves its slip to u - (cap/k) e/|e|.
  // Returns the number of points that slipped (all ranks).  Collective.
  bigint commit() override;
  std::string summary() override;    // the points at the slip limit and the slip work
  // add each interface point's spring stiffness kt A_i to k[i] (the dynamics'
  // stability bound; the traction's largest slope)
  void add_stiffness(double *k) const;

 private:
  double z0, layer, kt, cohesion, mu, normal, tau, kn;
  double **sl;            // slip (x, y) per atom
  double work_local;      // slip work sum cap |ds| of this rank's commits
  double eflag_energy;    // spring energy of the last force call (this rank)
  int in_layer(int i) const;
  void elastic(int i, double *e) const;
  double traction(int i, double *t) const;
  int at_limit(int i) const;
};

}    // namespace LAMMPS_NS

#endif
