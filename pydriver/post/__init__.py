"""Post-processing: dumps in, crack metrics, damage maps and VTK out.

- settings: how damage becomes cracks (the scene's [output] fields)
- bonds, bar, image: metrics, functions of arrays
- figures, vtk: writers
- analysis: one run's post-processing (RunAnalysis: prepare, per dumped load
  step, conclude), called by the driver after the runner's LAMMPS run

Dumps are read by pydriver.lammpsio's own text reader (full double precision,
positions as written); `lammpsio.universe` gives the same frames as an
MDAnalysis Universe (float32, positions from the box corner) for users'
own analysis.  Definitions of every metric are in doc/postprocessing.md.
"""

from ..lammpsio import bond_files, dump_files, frame, read_dump, read_local
from .analysis import (FRAME_METRICS, WRITERS, Frame, RunAnalysis, bond_crack_size,
                       crack_metrics, summarise)
from .bar import bar_crack_history, bar_cracks
from .bonds import (MIN_FRAGMENT_POINTS, bond_metrics, crack_geometry, fragment_junctions,
                    intact_components)
from .figures import (crack_windows, damage_map, deformed, disc_grid, disc_marker_size, disc_panel,
                      fragment_map, pyplot, strip)
from .image import T_ANGLE, disc_crack_image, image_metrics, rasterise
from .settings import CrackSettings
from .tables import seed_table
from .vtk import write_vtk

__all__ = ["bond_files", "dump_files", "frame", "read_dump", "read_local",
           "FRAME_METRICS", "WRITERS", "Frame", "RunAnalysis", "bond_crack_size",
           "crack_metrics", "summarise", "bar_crack_history", "bar_cracks",
           "MIN_FRAGMENT_POINTS", "bond_metrics", "crack_geometry", "fragment_junctions",
           "intact_components", "crack_windows", "damage_map", "deformed", "disc_grid", "disc_panel",
           "fragment_map", "disc_marker_size", "pyplot", "strip", "T_ANGLE", "disc_crack_image", "image_metrics",
           "rasterise", "CrackSettings", "seed_table", "write_vtk"]
