"""Locate the built plugin and start LAMMPS with it loaded.

The `lammps.plugins` entry point (pyproject.toml) points at `plugin_dir`, so the
wheel's `lmp` console script auto-loads `peri_unsatplugin.so`.  For the Python
module, `open_lammps()` makes the wheel's MPICH library loadable and sets
LAMMPS_PLUGIN_PATH before LAMMPS starts.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import sys
from pathlib import Path

PLUGIN_NAME = "peri_unsatplugin.so"
_REPO = Path(__file__).resolve().parents[1]


def plugin_dir() -> str:
    """Directory holding peri_unsatplugin.so (env PERI_UNSAT_PLUGIN_DIR overrides)."""
    env = os.environ.get("PERI_UNSAT_PLUGIN_DIR")
    if env:
        return env
    return str(_REPO / "build" / "plugins")


def plugin_path() -> Path:
    path = Path(plugin_dir()) / PLUGIN_NAME
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist: build the plugin with `make build`")
    return path


def _mpich_libdir() -> Path | None:
    for cand in (Path(sys.prefix) / "lib", Path(sys.base_prefix) / "lib"):
        if (cand / "libmpi.so.12").exists():
            return cand
    return None


def lammps_env(base: dict | None = None) -> dict:
    """Environment for an `lmp` subprocess: the MPICH library path, the plugin
    directory on LAMMPS_PLUGIN_PATH, one OpenMP thread.  A missing plugin is an
    error naming the file and `make build`."""
    env = dict(os.environ if base is None else base)
    libdir = _mpich_libdir()
    if libdir is not None:
        ld = [str(libdir)] + [p for p in env.get("LD_LIBRARY_PATH", "").split(":") if p]
        env["LD_LIBRARY_PATH"] = ":".join(dict.fromkeys(ld))
    paths = [str(plugin_path().parent)] + [p for p in env.get("LAMMPS_PLUGIN_PATH", "").split(":")
                                           if p]
    env["LAMMPS_PLUGIN_PATH"] = ":".join(dict.fromkeys(paths))
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


def lmp_binary() -> str:
    """The wheel's LAMMPS executable itself.  The venv's `lmp` script is a
    Python wrapper that starts it as a child: killing the wrapper would leave
    the executable running, so the driver starts the executable directly (with
    lammps_env(), which does what the wrapper's set-up does)."""
    import importlib.util

    spec = importlib.util.find_spec("lammps")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("the lammps package is not installed in this environment")
    exe = Path(spec.submodule_search_locations[0]) / "lmp"
    if not exe.exists():
        raise FileNotFoundError(f"{exe} does not exist: install lammps[mpi] into this environment")
    return str(exe)


def lmp_command(nprocs: int = 1) -> list[str]:
    """Command prefix that runs LAMMPS, under the venv's mpirun if nprocs > 1."""
    lmp = lmp_binary()
    if nprocs <= 1:
        return [lmp]
    bindir = Path(sys.executable).parent
    mpirun = shutil.which("mpirun", path=str(bindir)) or "mpirun"
    return [mpirun, "-np", str(nprocs), lmp]


def open_lammps(args: list[str] | None = None):
    """A `lammps.lammps` instance with the plugin loaded (screen output off by default)."""
    libdir = _mpich_libdir()
    if libdir is not None:
        ctypes.CDLL(str(libdir / "libmpi.so.12"), mode=ctypes.RTLD_GLOBAL)
    paths = [str(plugin_path().parent)] + [p for p in os.environ.get("LAMMPS_PLUGIN_PATH",
                                                                   "").split(":") if p]
    os.environ["LAMMPS_PLUGIN_PATH"] = ":".join(dict.fromkeys(paths))
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from lammps import lammps

    if args is None:
        args = ["-log", "none", "-screen", "none", "-nocite"]
    lmp = lammps(cmdargs=args)
    if not lmp.has_style("pair", "peri/unsat"):
        lmp.close()
        raise RuntimeError(f"LAMMPS did not auto-load {PLUGIN_NAME} from {plugin_dir()}")
    return lmp
