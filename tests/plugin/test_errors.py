"""Test 7: bad input stops LAMMPS with a clear error, a non-zero exit and no crash."""

import pytest

from builders import irregular_cloud, run_lmp, write_data

GOOD_COEFF = "pair_coeff * * 4.9e7 1.88e7 2.6e-3"


def peri_input(coeff=GOOD_COEFF, style="peri", extra="", pair="pair_style peri/unsat"):
    return f"""units si
boundary m m m
atom_style {style}
atom_modify map array
read_data points.data
{pair}
{coeff}
{extra}
run 0
"""


CASES = {
    "atom_style": (peri_input(style="atomic").replace("read_data points.data",
                   "region b block 0 1e-2 0 1e-2 0 1e-2\ncreate_box 1 b\n"
                   "create_atoms 1 single 5e-3 5e-3 5e-3\nmass 1 1.0"),
                   "requires atom_style peri"),
    "missing_values": (peri_input("pair_coeff * * 4.9e7 1.88e7"), "expected 'K G delta'"),
    "negative_K": (peri_input("pair_coeff * * -4.9e7 1.88e7 2.6e-3"),
                   "bulk modulus K = -49000000 must be positive"),
    "negative_G": (peri_input("pair_coeff * * 4.9e7 -1 2.6e-3"), "shear modulus G = -1"),
    "negative_delta": (peri_input("pair_coeff * * 4.9e7 1.88e7 -2.6e-3"),
                       "horizon delta = -0.0026 must be positive"),
    "n_le_1": (peri_input("pair_coeff * * 4.9e7 1.88e7 2.6e-3 20e3 1.0 0 1"),
               "van Genuchten n = 1 must be greater than 1"),
    "S2_lt_S1": (peri_input("pair_coeff * * 4.9e7 1.88e7 2.6e-3 20e3 2 0.6 0.4"),
                 "S2 = 0.4 must not be smaller than S1 = 0.6"),
    "empty_horizon": (peri_input("pair_coeff * * 4.9e7 1.88e7 2.0e-4"),
                      "has no neighbour inside its horizon"),
    "ramp_N": (peri_input(extra="fix r all suction/ramp 0 1e5 0"),
               "number of load steps N = 0 must be at least 1"),
    "ramp_negative": (peri_input(extra="fix r all suction/ramp -5 1e5 10"),
                      "suction values -5 and 100000 must be >= 0"),
    "ramp_variable": (peri_input(extra="variable k equal 12\nfix r all suction/ramp 0 1e5 10 step v_k"),
                      "must be an integer in 0..10"),
    "ramp_no_pair": (peri_input(pair="pair_style zero 3e-3", coeff="pair_coeff * *",
                                extra="fix r all suction/ramp 0 1e5 10"),
                     "fix suction/ramp requires pair_style peri/unsat"),
    "unknown_keyword": (peri_input().replace("pair_style peri/unsat", "pair_style peri/unsat bogus 1"),
                        "unknown keyword 'bogus'"),
    "no_map": (peri_input().replace("atom_modify map array\n", ""), "requires an atom map"),
    "influence": (peri_input(pair="pair_style peri/unsat influence cubic"),
                  "unknown influence function 'cubic'"),
    "partial_negative": (peri_input(pair="pair_style peri/unsat partial -1e-3"),
                         "partial-volume spacing -0.001 must be positive"),
    "partial_no_lattice": (peri_input(pair="pair_style peri/unsat partial lattice"),
                           "'partial lattice' needs a lattice command"),
    "cross_negative": (peri_input(coeff=GOOD_COEFF + "\npair_coeff 1 1 -3e-3"),
                       "cross-type horizon -0.003 must be >= 0"),
    "ramp_type": (peri_input(extra="fix r all suction/ramp 0 1e5 10 type 7"),
                  "type 7 must be between 1 and 1"),
    "ramp_step_not_variable": (peri_input(extra="fix r all suction/ramp 0 1e5 10 step k"),
                               "step needs a variable v_name (loop, index or equal style), got k"),
    "ramp_missing_variable": (peri_input(extra="fix r all suction/ramp 0 1e5 10 step v_nope"),
                              "variable nope does not exist"),
    # fracture, load stepping, contact
    "fracture_negative_G0": (peri_input(extra="fix c all peri/unsat/fracture pair 1 1 energy -1"),
                             "fracture energy G0 = -1 must be positive"),
    "fracture_sc_zero": (peri_input(extra="fix c all peri/unsat/fracture pair 1 1 stretch 0"),
                         "critical stretch s_c = 0 must be positive"),
    "fracture_other_pair": (peri_input(pair="pair_style zero 3e-3", coeff="pair_coeff * *",
                                       extra="fix c all peri/unsat/fracture pair 1 1 energy 1"),
                            "fix peri/unsat/fracture requires pair_style peri/unsat"),
    "fracture_no_pair_style": (peri_input(pair="", coeff="",
                                          extra="fix c all peri/unsat/fracture pair 1 1 energy 1"),
                               "the current pair style is none"),
    "fracture_unknown_keyword": (peri_input(extra="fix c all peri/unsat/fracture pair 1 1 tough 1"),
                                 "unknown keyword 'tough' after pair 1 1"),
    "fracture_no_criterion": (peri_input(extra="fix c all peri/unsat/fracture pair 1 1"),
                              "pair 1 1 needs 'energy G0', 'stretch s_c' and/or 'shear gamma_c'"),
    "fracture_band": (peri_input(extra="fix c all peri/unsat/fracture sequential 2 pair 1 1 energy 1"),
                      "sequential band 2 must be in (0, 1]"),
    "scatter_kind": (peri_input(extra="fix c all peri/unsat/fracture pair 1 1 stretch 1e-4 scatter gamma 2"),
                     "scatter 'gamma' must be weibull or normal"),
    "scatter_weibull": (peri_input(extra="fix c all peri/unsat/fracture pair 1 1 stretch 1e-4 scatter weibull 0.5"),
                        "Weibull modulus 0.5 must be >= 1"),
    "scatter_normal": (peri_input(extra="fix c all peri/unsat/fracture pair 1 1 stretch 1e-4 scatter normal 0.5"),
                       "coefficient of variation 0.5 must be in (0, 0.3]"),
    "scatter_per": (peri_input(extra="fix c all peri/unsat/fracture pair 1 1 stretch 1e-4 scatter normal 0.1 per atom"),
                    "scatter per 'atom' must be bond or point"),
    "scatter_seed": (peri_input(extra="fix c all peri/unsat/fracture seed -3 pair 1 1 stretch 1e-4"),
                     "seed -3 must be >= 0"),
    "fracture_select": (peri_input(extra="fix c all peri/unsat/fracture select near pair 1 1 energy 1"),
                        "select 'near' must be global or local"),
    "fracture_screen": (peri_input(extra="fix c all peri/unsat/fracture screen maybe pair 1 1 energy 1"),
                        "screen 'maybe' must be yes or no"),
    "relax_unconverged": (peri_input(extra="peri/unsat/relax 1 unconverged maybe"),
                          "unconverged 'maybe' must be stop or continue"),
    "relax_budget": (peri_input(extra="peri/unsat/relax 1 budget 0"),
                     "budget 0 (force evaluations per load step) must be >= 1"),
    "relax_passes": (peri_input(extra="peri/unsat/relax 1 passes 0"), "passes 0 must be at least 1"),
    "relax_ftol": (peri_input(extra="peri/unsat/relax 1 ftol -1e-5"),
                   "relative ftol -1e-5 must be positive and finite"),
    "relax_maxiter": (peri_input(extra="peri/unsat/relax 1 maxiter 0"), "maxiter 0 must be >= 1"),
    "relax_maxeval": (peri_input(extra="peri/unsat/relax 1 maxeval -4"), "maxeval -4 must be >= 1"),
    "relax_dmax_negative": (peri_input(extra="peri/unsat/relax 1 dmax -1e-4"),
                            "dmax -1e-4 must be positive"),
    "relax_line": (peri_input(extra="peri/unsat/relax 1 line wolfe"),
                   "line search 'wolfe' must be forcezero, quadratic or backtrack"),
    "relax_verbose": (peri_input(extra="peri/unsat/relax 1 verbose loud"), "loud"),
    "relax_dstress": (peri_input(extra="peri/unsat/relax 1 dstress 0"),
                      "dstress 0 must be positive (the largest rise of the suction stress"),
    "relax_missing_value": (peri_input(extra="peri/unsat/relax 1 mode dynamic passes"),
                            "peri/unsat/relax passes"),
    "fracture_loose": (peri_input(extra="fix c all peri/unsat/fracture loose 1 pair 1 1 energy 1"),
                       "loose 1 must be in (0, 1)"),
    "fracture_missing_value": (peri_input(extra="fix c all peri/unsat/fracture pair 1 1 energy 1 seed"),
                               "fix peri/unsat/fracture seed"),
    "relax_warm": (peri_input(extra="peri/unsat/relax 1 warm sometimes"), "sometimes"),
    "relax_other_pair": (peri_input(pair="pair_style zero 3e-3", coeff="pair_coeff * *",
                                    extra="peri/unsat/relax 1"),
                         "peri/unsat/relax requires pair_style peri/unsat"),
    "relax_mode": (peri_input(extra="peri/unsat/relax 1 mode fast"),
                   "mode 'fast' must be staggered, single, dynamic or newton"),
    "relax_negative_steps": (peri_input(extra="peri/unsat/relax -2"),
                             "number of load steps -2 must be >= 0"),
    "relax_dmax": (peri_input(extra="peri/unsat/relax 1 dmax 0.01"),
                   "dmax 0.01 exceeds half the mean point spacing"),
    "relax_keyword": (peri_input(extra="peri/unsat/relax 1 tolerance 3"),
                      "unknown keyword 'tolerance'"),
    "contact_negative": (peri_input(pair="pair_style peri/unsat contact -1 7.5e-4"),
                         "contact constant c_sh = -1 must be positive"),
    "contact_radius": (peri_input(pair="pair_style peri/unsat contact 1e19 0"),
                       "contact radius r_sh = 0 must be positive"),
}


@pytest.fixture(scope="module")
def datadir(tmp_path_factory):
    d = tmp_path_factory.mktemp("errors")
    X, V = irregular_cloud(n_side=4, seed=1)
    write_data(d / "points.data", X, V)
    return d


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_fails_cleanly(datadir, case):
    text, message = CASES[case]
    p = run_lmp(text, datadir, name=f"in.{case}")
    assert p.returncode != 0, p.stdout[-2000:]
    assert "ERROR" in p.stdout and message in p.stdout, p.stdout[-2000:]
    for crash in ("Segmentation", "signal", "core dumped", "Abort"):
        assert crash not in p.stdout


def test_good_input_runs(datadir):
    """Control: the same input with valid values runs."""
    p = run_lmp(peri_input(extra="fix r all suction/ramp 0 1e5 10"), datadir, name="in.good")
    assert p.returncode == 0, p.stdout[-2000:]
