"""Crack metrics on hand-made arrays: crack images, bar cracks, the intact-bond graph, crack size."""

import numpy as np
import pytest

from pydriver import post


def test_square_crack_grid_metrics():
    n, step, w = 200, 40, 2
    crack = np.zeros((n, n), bool)
    for c in range(20, n, step):
        crack[:, c:c + w] = True
        crack[c:c + w, :] = True
    domain = np.ones_like(crack)
    m = post.image_metrics(crack, domain, pixel=1.0, ring=8)
    assert m["cif"] == pytest.approx(crack.mean())
    assert m["cells"] == 36                       # 6 x 6 intact cells
    assert m["mean_cell_area"] == pytest.approx((~crack).sum() / 36)
    assert m["junctions"] == 25
    assert np.allclose(m["junction_angles"], 90.0, atol=6.0)
    assert m["junction_3_share"] == 0.0 and m["junction_t_share"] is None    # all X


def test_hexagonal_crack_grid_metrics():
    from skimage.draw import line
    n, a = 400, 30.0
    crack = np.zeros((n, n), bool)
    # honeycomb: vertices of hexagons with edge a; draw every edge
    for i in range(-2, 12):
        for j in range(-2, 12):
            cx = i * 1.5 * a
            cy = j * np.sqrt(3) * a + (i % 2) * np.sqrt(3) / 2 * a
            pts = [(cx + a * np.cos(t), cy + a * np.sin(t)) for t in np.arange(6) * np.pi / 3]
            for k in range(6):
                (x0, y0), (x1, y1) = pts[k], pts[(k + 1) % 6]
                rr, cc = line(int(round(y0)), int(round(x0)), int(round(y1)), int(round(x1)))
                ok = (rr >= 0) & (rr < n) & (cc >= 0) & (cc < n)
                crack[rr[ok], cc[ok]] = True
    from scipy.ndimage import binary_dilation
    crack = binary_dilation(crack)
    m = post.image_metrics(crack, np.ones_like(crack), pixel=1.0, ring=8)
    assert m["junctions"] > 50
    assert np.median(m["junction_angles"]) == pytest.approx(120.0, abs=6.0)
    assert np.mean(np.abs(np.array(m["junction_angles"]) - 120.0) < 15) > 0.9
    assert m["junction_3_share"] > 0.9 and m["junction_t_share"] < 0.1      # Y, not T


def test_brick_crack_pattern_has_t_junctions():
    """Running bond (bricks): every junction is a T (90, 90, 180 deg) while
    the mean angle is 120 deg as for a honeycomb; the T share tells them apart."""
    n, h, L, w = 240, 30, 60, 2
    crack = np.zeros((n, n), bool)
    for r in range(15, n, h):
        crack[r:r + w, :] = True                                 # bed joints
    for k, r in enumerate(range(15, n - h, h)):
        off = 0 if k % 2 == 0 else L // 2
        for c in range(10 + off, n, L):
            crack[r:r + h, c:c + w] = True                       # head joints, staggered
    m = post.image_metrics(crack, np.ones_like(crack), pixel=1.0, ring=8)
    assert m["junctions"] > 20
    assert m["junction_3_share"] > 0.9 and m["junction_t_share"] > 0.9
    assert np.mean(m["junction_angles"]) == pytest.approx(120.0, abs=5.0)


def test_bar_crack_classification():
    dx, L, delta = 1e-3, 40e-3, 3e-3
    xs = (np.arange(40) + 0.5) * dx
    X = np.array([(x, y, z) for x in xs for y in (0.5e-3, 1.5e-3) for z in (0.5e-3, 1.5e-3)])
    d = np.zeros(len(X))
    col = np.floor(X[:, 0] / dx).astype(int)
    d[(col == 10) | (col == 11)] = 0.45            # through crack between columns 10 and 11
    d[(col == 25) & (X[:, 2] > 1e-3)] = 0.3        # top half only: partial crack
    d[col == 0] = 0.4                              # detachment at the end wall
    c = post.bar_cracks(X, d, dx, L, delta)
    assert c["primary"] == [pytest.approx(11e-3)]
    assert c["secondary"] == [pytest.approx(25.5e-3)]
    assert c["end_zones"] == 1


def test_bar_through_cracks_are_separations_of_the_bond_graph():
    """Hand-made bond graph of a 40 x 2 x 2 bar (bonds up to 2 spacings): a
    damage band whose crossing bonds are all broken is a through crack; the
    same band with one crossing bond left intact is partial, however damaged
    its points; a gap that no reference bond crossed (the soil's faces at a
    full-height ridge) is no crack."""
    from scipy.spatial import cKDTree
    dx, L, delta = 1e-3, 40e-3, 3e-3
    xs = (np.arange(40) + 0.5) * dx
    X = np.array([(x, y, z) for x in xs for y in (0.5e-3, 1.5e-3) for z in (0.5e-3, 1.5e-3)])
    ids = np.arange(1, len(X) + 1)
    pairs = np.array(sorted(cKDTree(X).query_pairs(2.01 * dx)))
    ridge = (X[:, 0] > 30e-3) & (X[:, 0] < 31e-3)          # column 30: no soil bonds across
    keep = ~((X[pairs[:, 0], 0] < 30e-3) & (X[pairs[:, 1], 0] > 31e-3)
             | (X[pairs[:, 1], 0] < 30e-3) & (X[pairs[:, 0], 0] > 31e-3)) \
        & ~ridge[pairs[:, 0]] & ~ridge[pairs[:, 1]]
    bonds = ids[pairs[keep]]
    crosses = lambda b, x: ((X[b[:, 0] - 1, 0] < x) != (X[b[:, 1] - 1, 0] < x))   # noqa: E731
    d = np.zeros(len(X))
    col = np.floor(X[:, 0] / dx).astype(int)
    d[(col == 10) | (col == 11)] = 0.5
    d[(col == 20) | (col == 21)] = 0.5
    d[(col == 29) | (col == 31)] = 0.5                     # the soil's faces at the ridge
    cut10, cut20 = crosses(bonds, 11e-3), crosses(bonds, 21e-3)
    broken = np.r_[bonds[cut10], bonds[cut20][1:]]          # one bond across x = 21 mm intact
    ref = post.intact_components(ids, bonds, np.zeros((0, 2), int))[0]
    now = post.intact_components(ids, bonds, broken)[0]
    c = post.bar_cracks(X, d, dx, L, delta, 0.25, now, ref)
    assert c["primary"] == [pytest.approx(11e-3)]
    assert sorted(c["secondary"]) == [pytest.approx(21e-3), pytest.approx(29.5e-3),
                                      pytest.approx(31.5e-3)]
    damage_only = post.bar_cracks(X, d, dx, L, delta, 0.25)
    assert len(damage_only["primary"]) == 4                 # blind to intact and missing bonds


def test_bar_crack_history_follows_cracks_through_the_dumps():
    """Hand-made dumps: a crack partial at 60 kPa and through at 70 in span 1,
    one through at 80 in span 2, a secondary one at 65 beside the first, a
    second through crack in span 1 at 90 (secondary: its span has a primary),
    and a crack drifting by less than a horizon is one crack."""
    def row(s, p, q):
        return {"suction_Pa": s * 1e3, "primary_x_mm": p, "secondary_x_mm": q}
    rows = [row(50, [], []), row(60, [], [30.0]), row(65, [], [30.5, 40.0]),
            row(70, [31.0], [40.0]), row(80, [31.0, 75.0], [40.2]),
            row(90, [31.0, 42.0, 75.0], [])]
    h = post.bar_crack_history(rows, [10.0, 60.0, 110.0, 160.0], 3.0)
    assert [c["x_mm"] for c in h["cracks"]] == [31.0, 42.0, 75.0]
    assert [(c["first_Pa"], c["through_Pa"], c["primary"]) for c in h["cracks"]] == [
        (60e3, 70e3, True), (65e3, 90e3, False), (80e3, 80e3, True)]
    assert h["spans"] == 3 and h["through_spans"] == 2
    assert h["first_through_Pa"] == 70e3 and h["primary_window_Pa"] == 10e3
    assert h["partial_first"] == 1 and h["secondary_early"] == 1      # the one at 65 kPa
    none = post.bar_crack_history(rows[:3], [10.0, 60.0], 3.0)
    assert none["through_spans"] == 0 and none["first_through_Pa"] is None
    assert none["partial_first"] == 0 and none["secondary_early"] == 0


def two_blocks():
    """Two 5 x 5 point blocks side by side (ids 1-25 left, 26-50 right) with
    nearest-neighbour bonds inside each and 5 bonds across the interface."""
    ids = np.arange(1, 51)
    def tag(b, i, j):
        return 1 + 25 * b + 5 * i + j
    bonds = []
    for b in (0, 1):
        for i in range(5):
            for j in range(5):
                if i < 4:
                    bonds.append((tag(b, i, j), tag(b, i + 1, j)))
                if j < 4:
                    bonds.append((tag(b, i, j), tag(b, i, j + 1)))
    across = [(tag(0, i, 4), tag(1, i, 0)) for i in range(5)]
    return ids, np.array(bonds + across), np.array(across)


def test_fragments_are_the_components_of_the_intact_bond_graph():
    ids, bonds, across = two_blocks()
    m = post.bond_metrics(ids, bonds, across)        # a through crack between the blocks
    assert m["fragments"] == 2 and m["fragment_points"] == [25, 25]
    assert m["isolated_points"] == 0
    # 5 broken bonds, 10 ends on 10 points: 90 % of the ends on 9 of the 50 points
    assert m["broken_share90"] == pytest.approx(9 / 50)
    m = post.bond_metrics(ids, bonds, across[:4])    # one bond left across: one fragment
    assert m["fragments"] == 1 and m["fragment_points"] == [50]
    # 20 points is the smallest fragment counted
    assert post.bond_metrics(ids, bonds, across, min_points=26)["fragments"] == 0
    # a point whose bonds are all broken is isolated
    own = bonds[(bonds == 1).any(axis=1)]
    m = post.bond_metrics(ids, bonds, np.r_[across, own])
    assert m["isolated_points"] == 1 and m["fragment_points"] == [25, 24]


def test_a_bond_spanning_an_open_crack_does_not_hold_the_fragments():
    """Two blocks 1 mm apart per point; four of the five bonds across are
    broken.  The fifth holds them together while its ends move as the
    continuum does, and stops holding once the right block has moved 30 um
    across it (its ends parted by 3 % of its length, beyond open_strain):
    a bond in shear across a zigzag crack, which a stretch criterion keeps.
    A uniform free shrinkage (Y = X (1 - P)) is removed before the
    comparison: P = 2 % is no opening."""
    ids, bonds, across = two_blocks()
    X = np.array([(1e-3 * j + 5e-3 * b, 1e-3 * i, 0.0)        # tag(b, i, j): j along x
                  for b in (0, 1) for i in range(5) for j in range(5)])
    P = np.zeros(len(X))
    def fr(Y, P=P):
        return post.bond_metrics(ids, bonds, across[:4], opening=(X, Y, P, 5e-3))["fragments"]
    assert fr(X.copy()) == 1
    Y = X.copy()
    Y[25:, 1] += 30e-6                        # the right block slides along the bond's normal
    assert fr(Y) == 2
    assert post.bond_metrics(ids, bonds, across[:4])["fragments"] == 1   # intact bonds only
    assert fr(X * (1 - 0.02), np.full(len(X), 0.02)) == 1
    assert fr(X * (1 - 0.02)) == 0            # the shrinkage taken for openings: all bonds open
    # the isolated points still count intact bonds, not holding ones
    m = post.bond_metrics(ids, bonds, across[:4], opening=(X, Y, P, 5e-3))
    assert m["isolated_points"] == 0


def test_fragment_junctions_count_where_three_or_more_fragments_meet():
    """Hand-made labels on a 40 x 40 lattice (1 mm): a T (a line across, a
    half line down from it: one junction of 3), an X (four quadrants: one of
    4), two halves (none), and a brick pattern of 2 x 2 blocks staggered by
    half a block (T-junctions only, one per block corner that meets a
    block side)."""
    g = np.arange(40) + 0.5
    XY = np.array([(x, y) for x in g for y in g]) * 1e-3
    x, y = XY[:, 0] * 1e3, XY[:, 1] * 1e3
    r = 1.5e-3
    two = np.where(x < 20, 0, 1)
    assert post.fragment_junctions(XY, two, r) == (0, [])
    tee = np.where(y > 20, 2, np.where(x < 20, 0, 1))
    assert post.fragment_junctions(XY, tee, r) == (1, [3])
    cross = (x > 20).astype(int) + 2 * (y > 20)
    assert post.fragment_junctions(XY, cross, r) == (1, [4])
    # rows of 10 mm blocks, every other row shifted by 5 mm
    row = np.floor(y / 10).astype(int)
    brick = row * 10 + np.floor((x + 5 * (row % 2)) / 10).astype(int)
    nj, ways = post.fragment_junctions(XY, brick, r)
    assert set(ways) == {3}
    assert nj == 3 * (3 + 4)    # each of 3 row boundaries meets the 3 + 4 joints of its rows
    # points in no fragment are not a fragment
    assert post.fragment_junctions(XY, np.where(y > 20, -1, two), r) == (0, [])


def test_localisation_tells_a_band_from_diffuse_damage():
    """The same number of broken bonds (5) in a band (ends on 10 points) or
    spread (ends on 10 points too, but then 25 bonds spread over all 50
    points): 0.18 for the band, 0.9 for 25 bonds without a shared end."""
    ids, bonds, across = two_blocks()
    band = post.bond_metrics(ids, bonds, across)["broken_share90"]
    # 25 bonds, no two sharing a point: a perfect matching of the grid
    inside = bonds[:-5]
    used, spread = set(), []
    for a, b in inside:
        if a not in used and b not in used:
            spread.append((a, b))
            used |= {a, b}
    spread = np.array(spread)
    share = post.bond_metrics(ids, bonds, spread)["broken_share90"]
    k = 2 * len(spread)
    assert share == pytest.approx(np.ceil(0.9 * k - 1e-9) / 50)
    assert band < 0.2 < 0.7 < share


def test_bond_metrics_refuse_an_unknown_atom():
    ids, bonds, across = two_blocks()
    with pytest.raises(ValueError, match="not a soil point"):
        post.bond_metrics(ids[:-1], bonds, across)


def _lattice_bonds(shape, h, delta):
    from scipy.spatial import cKDTree
    g = [np.arange(n) * h for n in shape]
    X = np.array(np.meshgrid(*g, indexing="ij")).reshape(3, -1).T
    pairs = cKDTree(X).query_pairs(delta, output_type="ndarray")
    return X, pairs


@pytest.mark.parametrize("normals,shape", [("x", (60, 6, 4)), ("plane", (40, 40, 4))])
def test_equivalent_crack_area_of_a_plane_cut(normals, shape):
    """Every bond across the plane x = mid broken: the equivalent area is the
    cut's area (width x thickness), within the lattice's end effects (x) or
    its in-plane anisotropy (plane)."""
    h, delta = 1e-3, 3.015e-3
    X, pairs = _lattice_bonds(shape, h, delta)
    ids = np.arange(1, len(X) + 1)
    mid = (shape[0] // 2 - 0.5) * h
    across = pairs[(X[pairs[:, 0], 0] < mid) != (X[pairs[:, 1], 0] < mid)]
    volume = len(X) * h**3
    m = post.crack_geometry(ids, X, X, ids[pairs], ids[across], volume, normals)
    area = shape[1] * shape[2] * h * h
    assert m["crack_area_equiv"] == pytest.approx(area, rel=0.05 if normals == "x" else 0.10)
    # no broken bond: no area, no opening
    none = post.crack_geometry(ids, X, X, ids[pairs], ids[across[:0]], volume, normals)
    assert none == {"crack_area_equiv": 0.0, "opening_median": 0.0, "opening_p90": 0.0}
    # a band of three bond layers breaks more bonds than one sharp crack
    band = pairs[(np.minimum(X[pairs[:, 0], 0], X[pairs[:, 1], 0]) < mid + h)
                 & (np.maximum(X[pairs[:, 0], 0], X[pairs[:, 1], 0]) > mid - h)]
    assert post.crack_geometry(ids, X, X, ids[pairs], ids[band], volume,
                               normals)["crack_area_equiv"] > 1.5 * m["crack_area_equiv"]


def test_opening_is_the_displacement_jump_across_the_crack():
    """The right half moved rigidly by w: every broken bond across the cut
    jumps by w (any direction of w); bonds within one half jump by 0."""
    h, delta, w = 1e-3, 3.015e-3, np.array([7e-6, -2e-6, 1e-6])
    X, pairs = _lattice_bonds((20, 5, 3), h, delta)
    ids = np.arange(1, len(X) + 1)
    mid = 9.5 * h
    Y = X + (X[:, :1] > mid) * w
    across = pairs[(X[pairs[:, 0], 0] < mid) != (X[pairs[:, 1], 0] < mid)]
    m = post.crack_geometry(ids, X, Y, ids[pairs], ids[across], len(X) * h**3, "x")
    assert m["opening_median"] == pytest.approx(np.linalg.norm(w), rel=1e-9)
    assert m["opening_p90"] == pytest.approx(np.linalg.norm(w), rel=1e-9)
    inside = pairs[(X[pairs, 0] < mid).all(axis=1)][:10]
    m = post.crack_geometry(ids, X, Y, ids[pairs], ids[inside], len(X) * h**3, "x")
    assert m["opening_p90"] == pytest.approx(0.0, abs=1e-18)
    with pytest.raises(ValueError, match="normals must be"):
        post.crack_geometry(ids, X, Y, ids[pairs], ids[inside], 1.0, "z")


def test_skeleton_length_of_straight_and_diagonal_cracks():
    px = 0.25e-3
    dom = np.ones((80, 80), bool)
    crack = np.zeros_like(dom)
    crack[40, 10:70] = True                     # a straight crack 60 pixels long
    L = post.image_metrics(crack, dom, px)["skeleton_length"]
    assert L == pytest.approx(59 * px, abs=2 * px)
    crack = np.zeros_like(dom)
    idx = np.arange(10, 60)
    crack[idx, idx] = True                      # a diagonal one of 50 pixels
    L = post.image_metrics(crack, dom, px)["skeleton_length"]
    assert L == pytest.approx(49 * np.sqrt(2) * px, abs=2 * px)


def test_seed_table_gives_each_groups_mean_and_spread_over_its_seeds(capsys):
    # hand-computed: seeds (1, 3, nan) and (2, 6, 4): means 2 and 4, spreads 2 and 4
    groups = {"a": [(1, [1.0, 2.0]), (2, [3.0, float("nan")])], "b": [(1, [2.0, 6.0]), (2, [6.0, 2.0])]}
    stats = post.seed_table(groups, ["x", "y"], "g", 3)
    assert list(stats["a"][0]) == [2.0, 2.0] and list(stats["a"][1]) == [2.0, 0.0]
    assert list(stats["b"][0]) == [4.0, 4.0] and list(stats["b"][1]) == [4.0, 4.0]
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["g", "seed", "x", "y"] and len(lines) == 1 + 2 * 4
    assert lines[3].split() == ["a", "mean", "2", "2"]
