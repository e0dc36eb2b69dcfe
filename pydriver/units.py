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
