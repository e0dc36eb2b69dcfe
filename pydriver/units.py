"""SI <-> LAMMPS `units micro`, in one place.

Scenes are SI; LAMMPS runs in `units micro` (um, kPa, nN; energy 1e-15 J)
because its line searches stop on energy changes below 1e-8 energy units
(doc/units.md).  Each factor multiplies an SI value into micro units; divide
by it to come back (the input writer, the data-file writer and the
post-processing all use these).
"""

LENGTH = 1e6          # m -> um
VOLUME = 1e18         # m^3 -> um^3
PRESSURE = 1e-3       # Pa -> kPa
ENERGY_AREA = 1e3     # J/m^2 -> 1e-15 J / um^2
FORCE_VOL2 = 1e-27    # N/m^6 -> nN / um^6
STIFF_AREA = 1e-9     # Pa/m -> kPa / um
DENSITY = 1e-3        # kg/m^3 -> pg/um^3
TIME = 1e6            # s -> us
VELOCITY = 1.0        # m/s -> um/us
MOBILITY = 1e9        # m^2/(Pa s) -> um^2/(kPa us)
COMPLIANCE = 1e3      # 1/Pa -> 1/kPa

# display units of maps, titles and tables (SI -> mm, SI -> kPa)
MM = 1e3              # m -> mm
KPA = 1e-3            # Pa -> kPa

# by dimension (the scene schema's `dim`): SI -> micro
BY_DIMENSION = {"length": LENGTH, "pressure": PRESSURE, "energy/area": ENERGY_AREA,
                "force/volume^2": FORCE_VOL2, "pressure/length": STIFF_AREA, "density": DENSITY,
                "time": TIME, "velocity": VELOCITY, "compliance": COMPLIANCE}


def to_micro(value: float, dim: str | None) -> float:
    """An SI value of a scene field with dimension dim, in LAMMPS units micro."""
    return value * BY_DIMENSION[dim] if dim else value


# unit symbols a scene may write -> (dimension, factor to SI)
SYMBOLS = {
    "m": ("length", 1.0), "cm": ("length", 1e-2), "mm": ("length", 1e-3), "um": ("length", 1e-6),
    "m^2": ("area", 1.0), "cm^2": ("area", 1e-4), "mm^2": ("area", 1e-6),
    "Pa": ("pressure", 1.0), "kPa": ("pressure", 1e3), "MPa": ("pressure", 1e6),
    "GPa": ("pressure", 1e9),
    "J/m^2": ("energy/area", 1.0), "N/m": ("energy/area", 1.0), "mJ/m^2": ("energy/area", 1e-3),
    "N/m^6": ("force/volume^2", 1.0),
    "kg/m^3": ("density", 1.0),
    "Pa*m^0.5": ("toughness", 1.0), "kPa*m^0.5": ("toughness", 1e3),
    "s": ("time", 1.0), "min": ("time", 60.0), "h": ("time", 3600.0), "day": ("time", 86400.0),
    "m/s": ("velocity", 1.0), "mm/h": ("velocity", 1e-3 / 3600), "mm/day": ("velocity", 1e-3 / 86400),
    "1/Pa": ("compliance", 1.0), "1/kPa": ("compliance", 1e-3), "1/MPa": ("compliance", 1e-6),
    "K": ("temperature", 1.0),
    "Pa/m": ("pressure/length", 1.0), "kPa/mm": ("pressure/length", 1e6),
    "MPa/m": ("pressure/length", 1e6), "GPa/m": ("pressure/length", 1e9),
}


def available_memory() -> int:
    """Bytes of memory available to a new run (MemAvailable)."""
    import os
    from pathlib import Path
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
