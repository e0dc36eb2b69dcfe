/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: internal fix PERI_UNSAT_BONDS, created by pair_style peri/unsat.
   Owns the per-atom bond families (reference partners and lengths, broken
   flags, accumulated bond work) and the weighted volume (the per-atom suction
   lives in PERI_UNSAT_SUCTION);
   bonds break only through break_bond().
   All of it migrates with atoms and is written to restart files.
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_FIX_BONDS_H
#define PERI_UNSAT_FIX_BONDS_H

#include "fix.h"

#include <array>
#include <functional>
#include <vector>

namespace LAMMPS_NS {

class FixPeriUnsatBonds : public Fix {
 public:
  FixPeriUnsatBonds(class LAMMPS *, int, char **);
  ~FixPeriUnsatBonds() override;
  int setmask() override;
  void init() override;
  void init_list(int, class NeighList *) override;
  void setup_pre_force(int) override;
  void min_pre_force(int) override {}
  void pre_force(int) override {}

  void grow_arrays(int) override;
  void copy_arrays(int, int, int) override;
  void set_arrays(int) override;
  int pack_exchange(int, double *) override;
  int unpack_exchange(int, double *) override;
  void write_restart(FILE *) override;
  void restart(char *) override;
  int pack_restart(int, double *) override;
  void unpack_restart(int, int) override;
  int size_restart(int) override;
  int maxsize_restart() override;
  double memory_usage() override;

  void build_families();    // find reference partners; called once, before the first force

  // the operations on the bond state (the other styles read the arrays below
  // and change them only through these):
  // break bond k of local atom i (its partner entry is marked broken and this
  // rank's bond_version bumped, so the pair rebuilds its cache); 1 if it was
  // intact
  int break_bond(int i, int k);
  // the bonds broken since clear_break_log(), as (local atom, slot) in the
  // order they broke, or nullptr where that history does not describe the
  // current bond state and indices (a local atom moved to another index, or
  // the families were built or read since): the pair's bond cache follows
  // the breaks by it instead of being rebuilt
  const std::vector<std::array<int, 2>> *break_log() const;
  void clear_break_log();
  // the history of bond k of local atom i at an accepted state: its work w,
  // mechanical extension em and bond force density T
  void accept_state(int i, int k, double w, double em, double T)
  {
    work[i][k] = w;
    emech[i][k] = em;
    tbond[i][k] = T;
  }
  // the local or ghost index of the partner of bond k of atom i, its closest
  // image; an error naming `who` if the partner is on no rank's reach here
  int partner_index(int i, int k, const char *who) const;
  // 1 if local atom i has an intact bond (its own store: no ghost needed)
  int has_intact_bond(int i) const
  {
    for (int k = 0; k < npartner[i]; k++)
      if (partner[i][k] > 0) return 1;
    return 0;
  }

  // per-atom data (local atoms only)
  int *npartner;        // number of bonds in the reference family
  tagint **partner;     // partner tags; a negative tag marks a broken bond
  double **r0;          // reference bond length |X_j - X_i| (m)
  double **work;        // work done on the bond up to the last accepted state (J/m^6)
  double **emech;       // mechanical extension of the bond at the last accepted state (m)
  double **tbond;       // bond force density t_ij + t_ji at the last accepted state (N/m^6)
  double *wvolume;      // weighted volume m_i = sum omega r0^2 nu V_j (m^5 for omega = 1/r0)
  double *vref;         // sum of V_j over the reference family (m^3), for damage

  int maxpartner;       // max family size over all atoms (array width)
  int built;            // 1 once families exist (restart keeps them)
  int restored;         // 1 when the families came from a restart file
  bigint natoms_built;  // number of atoms when the families were built
  bigint bond_version;  // bumped whenever a bond breaks: pair rebuilds its cache

 private:
  class NeighList *list;
  class PairPeriUnsat *pair;
  int nmax;
  void grow_partner_width(int);
  std::vector<std::array<int, 2>> breaks;    // the break log (break_log())
  bigint breaks_from;                        // bond_version at its start; -1: no log
  tagint first_atom_where(const std::function<bool(int)> &);
};

}    // namespace LAMMPS_NS

#endif
