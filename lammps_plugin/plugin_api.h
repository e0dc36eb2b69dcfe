/* -*- c++ -*- ----------------------------------------------------------
   peri-unsat: the LAMMPS plugin interface, declared here because the PyPI
   wheel ships no lammpsplugin.h.  Layout follows the LAMMPS manual
   ("Writing plugins"): the fields must stay in this order.
------------------------------------------------------------------------- */

#ifndef PERI_UNSAT_PLUGIN_API_H
#define PERI_UNSAT_PLUGIN_API_H

extern "C" {

typedef void *(lammpsplugin_factory1)(void *);
typedef void *(lammpsplugin_factory2)(void *, int, char **);

typedef struct {
  const char *version;    // LAMMPS version string the plugin was built for
  const char *style;      // "pair", "fix", "compute", "command", ...
  const char *name;       // style name as used in an input
  const char *info;       // one-line description
  const char *author;     // author and contact
  union {
    lammpsplugin_factory1 *v1;    // pair, bond, ... : T *(LAMMPS *)
    lammpsplugin_factory2 *v2;    // fix, compute    : T *(LAMMPS *, int, char **)
  } creator;
  void *handle;    // dlopen() handle, filled in by LAMMPS
} lammpsplugin_t;

typedef void (*lammpsplugin_regfunc)(lammpsplugin_t *, void *);

void lammpsplugin_init(void *lmp, void *handle, void *regfunc);
}

#endif
