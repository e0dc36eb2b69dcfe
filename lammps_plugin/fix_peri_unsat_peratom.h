/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: base of the internal fixes that own fixed-width per-atom
   arrays (PERI_UNSAT_SUCTION, PERI_UNSAT_RELAX_STATE, peri/unsat/friction).
   A derived fix declares its arrays once in its constructor (add_vector,
   add_array), then calls start(); this base grows them with the atoms, copies
   them, migrates them (exchange) and writes them to restart files, in the
   order they were declared: per atom [1 + width, values ...].
   (PERI_UNSAT_BONDS keeps its own: its width grows with the largest family.)
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_FIX_PERATOM_H
#define PERI_UNSAT_FIX_PERATOM_H

#include "fix.h"

#include <vector>

namespace LAMMPS_NS {

class FixPeriUnsatPerAtom : public Fix {
 public:
  FixPeriUnsatPerAtom(class LAMMPS *, int, char **);
  ~FixPeriUnsatPerAtom() override;

  void grow_arrays(int) override;
  void copy_arrays(int, int, int) override;
  void set_arrays(int) override;
  int pack_exchange(int, double *) override;
  int unpack_exchange(int, double *) override;
  int pack_restart(int, double *) override;
  void unpack_restart(int, int) override;
  int size_restart(int) override { return 1 + width; }
  int maxsize_restart() override { return 1 + width; }
  double memory_usage() override;

 protected:
  // declare a per-atom vector or array of ncols columns (constructor only)
  void add_vector(double **vec, const char *name);
  void add_array(double ***arr, int ncols, const char *name);
  // allocate the declared arrays for the atoms there are, register with
  // Atom (GROW, and RESTART with restart_peratom), set every local atom
  void start();
  virtual void init_atom(int) {}       // a new atom's values (after zeroing)
  virtual void arrays_grown() {}       // after every grow (e.g. vector_atom)

 private:
  struct Slot {
    double **vec;       // the owner's vector pointer, or nullptr
    double ***arr;      // the owner's array pointer, or nullptr
    int ncols;
    const char *name;
  };
  std::vector<Slot> slots;
  int width = 0;        // doubles per atom over all slots
  int nmax_store = 0;
  int started = 0;
  double &at(const Slot &s, int i, int c) { return s.vec ? (*s.vec)[i] : (*s.arr)[i][c]; }
};

}    // namespace LAMMPS_NS

#endif
