"""peri-unsat Python driver: find the plugin, open LAMMPS, run scenes."""

from .plugin import plugin_dir, plugin_path, lammps_env, open_lammps, lmp_command

__all__ = ["plugin_dir", "plugin_path", "lammps_env", "open_lammps", "lmp_command"]
