# peri-unsat: builds the LAMMPS plugin peri_unsatplugin.so against the
# LAMMPS of the PyPI wheel in the project virtual environment (.venv).
#
#   cmake -S . -B build -DCMAKE_BUILD_TYPE=Release && cmake --build build
#
# The wheel's own LAMMPSConfig.cmake computes its prefix one directory too
# high, so we declare the headers ourselves from the installed package.
#
# Installing copies the plugin to <prefix>/lib/lammps/plugins, a directory to
# put on LAMMPS_PLUGIN_PATH:  cmake --install build --prefix ~/.local
cmake_minimum_required(VERSION 3.16)

if(CMAKE_SOURCE_DIR STREQUAL CMAKE_BINARY_DIR)
  message(FATAL_ERROR "peri-unsat: in-source builds are refused (they would mix build files "
                      "with the sources); use a build directory: cmake -S . -B build")
endif()

set(PERI_UNSAT_VENV "${CMAKE_CURRENT_SOURCE_DIR}/.venv" CACHE PATH "virtual environment with lammps[mpi]")
# the plugin must use the wheel's MPICH: Debian's OpenMPI loads but aborts
if(NOT DEFINED CMAKE_CXX_COMPILER AND EXISTS "${PERI_UNSAT_VENV}/bin/mpicxx")
  set(CMAKE_CXX_COMPILER "${PERI_UNSAT_VENV}/bin/mpicxx")
endif()

project(peri_unsat LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "build type" FORCE)
endif()

set(PERI_UNSAT_PYTHON "${PERI_UNSAT_VENV}/bin/python" CACHE FILEPATH "python that has the lammps wheel")
execute_process(
  COMMAND "${PERI_UNSAT_PYTHON}" -c
          "import importlib.util as u; print(u.find_spec('lammps').submodule_search_locations[0])"
  OUTPUT_VARIABLE LAMMPS_PKG_DIR OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _rc)
if(NOT _rc EQUAL 0 OR NOT EXISTS "${LAMMPS_PKG_DIR}/include/lammps/pair.h")
  message(FATAL_ERROR "no LAMMPS wheel found by ${PERI_UNSAT_PYTHON}; run 'make venv' first")
endif()
message(STATUS "LAMMPS wheel: ${LAMMPS_PKG_DIR}")
# the version the plugin is built against, in LAMMPS' own format ("22 Jul 2025"):
# LAMMPS warns when a plugin built for another version is loaded (the wheel ships
# no version.h, so it comes from the package's version number)
execute_process(
  COMMAND "${PERI_UNSAT_PYTHON}" -c
          "import datetime, lammps; d = datetime.datetime.strptime(str(lammps.__version__), '%Y%m%d'); print(f'{d.day} {d:%b} {d.year}')"
  OUTPUT_VARIABLE PERI_UNSAT_LAMMPS_VERSION OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _rc)
if(NOT _rc EQUAL 0 OR PERI_UNSAT_LAMMPS_VERSION STREQUAL "")
  message(FATAL_ERROR "cannot read the LAMMPS wheel's version with ${PERI_UNSAT_PYTHON}")
endif()
message(STATUS "LAMMPS version built against: ${PERI_UNSAT_LAMMPS_VERSION}")

# headers only: LAMMPS symbols resolve against the liblammps the host
# process (lmp or the Python module) has already loaded
add_library(lammps_headers INTERFACE)
target_include_directories(lammps_headers INTERFACE "${LAMMPS_PKG_DIR}/include/lammps")
target_compile_definitions(lammps_headers INTERFACE LAMMPS_SMALLBIG)

add_library(peri_unsatplugin MODULE
  lammps_plugin/peri_unsat_plugin.cpp
  lammps_plugin/pair_peri_unsat.cpp
  lammps_plugin/pair_peri_unsat_omp.cpp
  lammps_plugin/fix_peri_unsat_bonds.cpp
  lammps_plugin/fix_peri_unsat_peratom.cpp
  lammps_plugin/fix_peri_unsat_suction.cpp
  lammps_plugin/fix_suction_ramp.cpp
  lammps_plugin/compute_peri_unsat_atom.cpp
  lammps_plugin/fix_peri_unsat_fracture.cpp
  lammps_plugin/fix_peri_unsat_friction.cpp
  lammps_plugin/fix_peri_unsat_flow.cpp
  lammps_plugin/fix_peri_unsat_relax_state.cpp
  lammps_plugin/fix_peri_unsat_dynamics.cpp
  lammps_plugin/fix_peri_unsat_newton.cpp
  lammps_plugin/peri_unsat_precond.cpp
  lammps_plugin/compute_peri_unsat_bond_local.cpp
  lammps_plugin/peri_unsat_relax.cpp
  lammps_plugin/peri_unsat_relax_modes.cpp)
# Eigen (headers only; the sparse Cholesky factorisation of mode newton) from
# the PyPI package cmeel-eigen in the same environment
execute_process(
  COMMAND "${PERI_UNSAT_PYTHON}" -c
          "import sysconfig; print(sysconfig.get_paths()['purelib'])"
  OUTPUT_VARIABLE _purelib OUTPUT_STRIP_TRAILING_WHITESPACE)
set(PERI_UNSAT_EIGEN "${_purelib}/cmeel.prefix/include/eigen3")
if(NOT EXISTS "${PERI_UNSAT_EIGEN}/Eigen/SparseCholesky")
  message(FATAL_ERROR "no Eigen headers at ${PERI_UNSAT_EIGEN}; run 'make venv' (it installs "
                      "cmeel-eigen from requirements.txt)")
endif()
target_include_directories(peri_unsatplugin PRIVATE lammps_plugin)
target_include_directories(peri_unsatplugin SYSTEM PRIVATE "${PERI_UNSAT_EIGEN}")
target_link_libraries(peri_unsatplugin PRIVATE lammps_headers)
target_compile_options(peri_unsatplugin PRIVATE -Wall -Wextra -Wno-unused-parameter)
# no errno from sqrt and no floating-point traps: the compiler may then take
# the bond lengths' square roots and divisions in vector registers.  Neither
# changes a result: every operation, its rounding and its order stay as
# written (no -ffast-math).  No contraction of a * b + c into one fused
# multiply-add either: the AVX-512 and AVX2 versions of the bond loops
# (PERI_UNSAT_VECTOR_CLONES) then give the same bits as the baseline x86-64 one
target_compile_options(peri_unsatplugin PRIVATE -fno-math-errno -fno-trapping-math -ffp-contract=off)
# OpenMP (pair_style peri/unsat/omp): compiled with -fopenmp, linked to the
# OpenMP runtime the wheel's liblammps already loads, so that the process has
# one thread pool (a second libgomp would start its own)
file(GLOB PERI_UNSAT_GOMP "${LAMMPS_PKG_DIR}/../lammps.libs/libgomp*.so*")
if(PERI_UNSAT_GOMP)
  list(GET PERI_UNSAT_GOMP 0 PERI_UNSAT_GOMP)
  get_filename_component(_gomp_dir "${PERI_UNSAT_GOMP}" DIRECTORY)
  message(STATUS "OpenMP runtime of the wheel: ${PERI_UNSAT_GOMP}")
  target_compile_options(peri_unsatplugin PRIVATE -fopenmp)
  target_link_libraries(peri_unsatplugin PRIVATE "${PERI_UNSAT_GOMP}")
  set_target_properties(peri_unsatplugin PROPERTIES BUILD_RPATH "${_gomp_dir}"
                        INSTALL_RPATH "${_gomp_dir}")
else()
  find_package(OpenMP REQUIRED COMPONENTS CXX)
  message(STATUS "the wheel ships no libgomp; the plugin links the compiler's OpenMP runtime")
  target_link_libraries(peri_unsatplugin PRIVATE OpenMP::OpenMP_CXX)
endif()
target_compile_definitions(peri_unsatplugin PRIVATE
  PERI_UNSAT_LAMMPS_VERSION="${PERI_UNSAT_LAMMPS_VERSION}")
set_target_properties(peri_unsatplugin PROPERTIES PREFIX "" SUFFIX ".so"
  LIBRARY_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/plugins")
install(TARGETS peri_unsatplugin LIBRARY DESTINATION lib/lammps/plugins)
