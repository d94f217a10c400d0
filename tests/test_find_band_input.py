"""find_band on integer input (exact or refused) and on degenerate shapes and ends.

The reference is a dynamic program in plain Python integers (arbitrary precision, no
wrap-around), written on the public layouts and independent of jaxshear: the optimum
over all paths on square and tilted site and bond lattices, free or fixed ends, and the
recursion over generations of the hierarchical lattice.
"""

from __future__ import annotations

import numpy as np
import pytest

import jaxshear

STEPS = {"square": (-1, 0, 1), "tilted": (-1, 1)}
INT64_MAX = 2**63 - 1


def on_lattice(lattice, x, y):
    return lattice == "square" or (x + y) % 2 == 0


def exact_optimum(field, lattice, disorder, objective="min", start=None, end=None):
    """Min or max over every directed path of its sum, in Python integers; None if no
    path joins the given ends."""
    f = np.asarray(field).tolist()  # Python ints
    opt = min if objective == "min" else max
    steps = STEPS[lattice]
    width = len(f[0])
    length = len(f) + (1 if disorder == "bond" else 0)

    def allowed(y):
        return on_lattice(lattice, 0, y) and (start is None or y == start)

    if disorder == "site":
        best = [f[0][y] if allowed(y) else None for y in range(width)]
    else:
        best = [0 if allowed(y) else None for y in range(width)]
    for x in range(1, length):
        new = [None] * width
        for y in range(width):
            if best[y] is None:
                continue
            for k, s in enumerate(steps):
                y2 = (y + s) % width
                cand = best[y] + (f[x][y2] if disorder == "site" else f[x - 1][y][k])
                new[y2] = cand if new[y2] is None else opt(new[y2], cand)
        best = new
    ends = [v for y, v in enumerate(best) if v is not None and (end is None or y == end)]
    return opt(ends) if ends else None


def exact_hierarchical(field, s, b, objective="min"):
    """The recursion over generations in Python integers: a block costs the optimum over
    its b branches of the sum over their s segments."""
    opt = min if objective == "min" else max
    level = np.asarray(field).tolist()
    while len(level) > 1:
        level = [
            [
                opt(sum(level[xb * s + sg][yb * b + br] for sg in range(s)) for br in range(b))
                for yb in range(len(level[0]) // b)
            ]
            for xb in range(len(level) // s)
        ]
    return level[0][0]


def band_sum(field, disorder, band):
    """The band's own sum in Python integers, from its rows and steps."""
    f = np.asarray(field).tolist()
    if disorder == "site":
        return sum(f[x][int(y)] for x, y in enumerate(band.rows))
    return sum(f[x][int(band.rows[x])][int(k)] for x, k in enumerate(band.step_index))


def check_exact(field, lattice, disorder, objective="min", start=None, end=None):
    band = jaxshear.find_band(
        field, lattice, disorder, objective=objective, start_row=start, end_row=end
    )
    expect = exact_optimum(field, lattice, disorder, objective, start, end)
    assert isinstance(band.energy, int)
    assert band.energy == expect
    assert band_sum(field, disorder, band) == expect  # the band is a path of that sum
    if start is not None:
        assert band.rows[0] == start
    if end is not None:
        assert band.rows[-1] == end


def shape(lattice, disorder, length=5, width=6):
    return (length, width) if disorder == "site" else (length - 1, width, len(STEPS[lattice]))


# start_row, end_row: reachable, on the tilted lattice x + y even (L = 5, W = 6)
ENDS = {"square": [(None, None), (1, None), (1, 4)], "tilted": [(None, None), (2, None), (2, 4)]}
VARIANTS = [
    (lattice, disorder, start, end)
    for lattice in ("square", "tilted")
    for disorder in ("site", "bond")
    for start, end in ENDS[lattice]
]


def largest_admitted(cells, fixed_start):
    """The largest max|value| that find_band documents as summed exactly."""
    return (2**61 - 1) // cells if fixed_start else INT64_MAX // cells


# --- (a) exact against the Python-integer dynamic program -------------------------------
@pytest.mark.parametrize(("lattice", "disorder", "start", "end"), VARIANTS)
def test_energy_is_exact_or_refused_at_every_scale(lattice, disorder, start, end):
    rng = np.random.default_rng(VARIANTS.index((lattice, disorder, start, end)))
    shp = shape(lattice, disorder)
    cells = 5 if disorder == "site" else 4
    top = largest_admitted(cells, start is not None)
    bound = r"2\*\*61" if start is not None else r"2\*\*63"
    # small fields; fields whose path sums come within 10**4 of the bound (any wrap-around
    # would show); and fields beyond it, which must be refused
    fields = [rng.integers(-9, 10, size=shp), rng.integers(0, 3, size=shp)]
    for hi in (top, 2 * top, 4 * top):
        lo = hi - 10**4
        fields += [
            rng.integers(lo, hi, size=shp, endpoint=True),  # sums near +n hi
            rng.integers(-hi, -lo, size=shp, endpoint=True),  # sums near -n hi
            rng.integers(-hi, hi, size=shp, endpoint=True),
        ]
    refused = 0
    for field in fields:
        field = field.astype(np.int64)
        top_here = max(int(field.max()), -int(field.min()))
        for objective in ("min", "max"):
            if top_here <= top:
                check_exact(field, lattice, disorder, objective, start, end)
                continue
            with pytest.raises(ValueError, match=rf"^density: .*n \* max\|value\| < {bound}"):
                jaxshear.find_band(
                    field, lattice, disorder, objective=objective, start_row=start, end_row=end
                )
            refused += 1
    assert refused == 2 * 3 * 2  # every field past the bound (2 scales, 3 kinds, 2 objectives)


@pytest.mark.parametrize(("b", "s"), [(2, 2), (3, 2)])
def test_hierarchical_energy_is_exact_or_refused(b, s):
    rng = np.random.default_rng(b * 10 + s)
    n = 2
    shp, cells = (s**n, b**n), s**n
    top = INT64_MAX // cells
    for field in (
        rng.integers(-9, 10, size=shp),
        rng.integers(top - 10**4, top, size=shp, endpoint=True),
        rng.integers(-top, -top + 10**4, size=shp, endpoint=True),
    ):
        for objective in ("min", "max"):
            band = jaxshear.find_band(
                field, "hierarchical", "bond", branches=b, segments=s, objective=objective
            )
            expect = exact_hierarchical(field, s, b, objective)
            assert band.energy == expect
            assert sum(int(field[x, y]) for x, y in enumerate(band.rows)) == expect
    with pytest.raises(ValueError, match=rf"< 2\*\*63 .*n = N = {cells} bonds"):
        jaxshear.find_band(np.full(shp, top + 1), "hierarchical", "bond", branches=b, segments=s)


# --- unsigned and narrow integer dtypes -----------------------------------------------------
DTYPES = [np.int8, np.int16, np.int32, np.uint8, np.uint16, np.uint32, np.int64, np.uint64]


def test_integer_dtypes_are_cast_exactly_within_the_bound_and_refused_beyond():
    for dtype in DTYPES:
        info = np.iinfo(dtype)
        rng = np.random.default_rng(int(info.bits))
        top = min(int(info.max), INT64_MAX // 5)
        lo = max(int(info.min), -top)
        field = rng.integers(lo, top, size=(5, 6), endpoint=True, dtype=dtype)
        field[0, :] = top  # sums beyond the dtype's own range
        for objective in ("min", "max"):
            check_exact(field, "square", "site", objective)
            check_exact(field, "tilted", "site", objective)
            check_exact(field // 8, "tilted", "site", objective, start=2)  # 5 top / 8 < 2**61
            check_exact(np.full((5, 6), lo, dtype), "square", "site", objective)
        # past the bound (uint64 2**63 used to wrap to a band of energy 0)
        for value in (INT64_MAX // 5 + 1, 2**63, 2**64 - 1, -(2**63)):
            if info.min <= value <= info.max:
                with pytest.raises(
                    ValueError, match=rf"n = L = 5 sites .*max\|value\| = {abs(value)}, n \*"
                ):
                    jaxshear.find_band(np.full((5, 6), value, dtype=dtype))


# --- (b) refusals naming the field and the bound ---------------------------------------------
@pytest.mark.parametrize(
    ("field", "kwargs", "match"),
    [
        # 4 * 2**62 = 2**64 used to give energy 0
        (np.full((4, 3), 2**62, np.int64), {}, r"n = L = 4 sites.*= 4611686018427387904,"),
        # -(-2**63) overflows the negation of objective "max"
        (np.full((4, 3), -(2**63), np.int64), {"objective": "max"}, r"< 2\*\*63.*n = L = 4"),
        (np.full((4, 3), -(2**63), np.int64), {}, r"< 2\*\*63.*= 9223372036854775808,"),
        # the fixed start's sentinel 2**62 needs sums below 2**61
        (np.full((4, 3), 2**59, np.int64), {"start_row": 0}, r"fixed start.*< 2\*\*61"),
        (np.full((4, 3, 3), 2**59, np.int64), {"start_row": 0}, r"n = L - 1 = 4 bonds"),
    ],
)
def test_integer_overflow_is_refused_with_the_bound(field, kwargs, match):
    disorder = "bond" if field.ndim == 3 else "site"
    with pytest.raises(ValueError, match=r"^density: integer entries .*" + match):
        jaxshear.find_band(field, "square", disorder, **kwargs)


@pytest.mark.parametrize(
    ("shp", "lattice", "disorder", "match"),
    [
        ((0, 5), "square", "site", r"\(0, 5\) .*\(L, W\) with L >= 2, W >= 3: length"),
        ((5, 0), "square", "site", r"\(5, 0\) .*\(L, W\) with L >= 2, W >= 3: width"),
        ((1, 5), "square", "site", r"\(1, 5\) .*L >= 2, W >= 3: length \(L\) must be >= 2"),
        ((0, 0), "tilted", "site", r"\(0, 0\) .*\(L, W\) with L >= 2, W >= 4 even"),
        ((4, 2), "tilted", "site", r"\(4, 2\) .*W >= 4 even: width"),
        ((4, 5), "tilted", "site", r"\(4, 5\) .*W >= 4 even: width \(W\) must be even"),
        ((0, 5, 3), "square", "bond", r"\(0, 5, 3\) .*\(L - 1, W, 3\) with L >= 2"),
        ((3, 0, 2), "tilted", "bond", r"\(3, 0, 2\) .*\(L - 1, W, 2\) with L >= 2, W >= 4"),
        ((0, 0), "hierarchical", "bond", r"\(0, 0\) .*\(s\*\*n, b\*\*n\) = \(2\*\*n, 2\*\*n\)"),
        ((1, 1), "hierarchical", "bond", r"\(1, 1\) .*with n >= 1: length \(N\)"),
        ((4, 0), "hierarchical", "bond", r"\(4, 0\) .*width must be b\*\*n = 4"),
    ],
)
def test_empty_and_degenerate_shapes_are_refused_naming_the_rule(shp, lattice, disorder, match):
    for dtype in (np.float64, np.int64):
        with pytest.raises(ValueError, match=r"^density: shape " + match):
            jaxshear.find_band(np.zeros(shp, dtype), lattice, disorder)


@pytest.mark.parametrize(
    ("shp", "lattice", "match"),
    [
        ((4, 5, 0), "square", r"3 bonds per site .*\(L - 1, W, 3\) .*got 0 \(shape \(4, 5, 0\)\)"),
        ((4, 6, 0), "tilted", r"2 bonds per site .*\(L - 1, W, 2\) with L >= 2, W >= 4 even; got"),
        ((4, 0), "square", r"3 axes for bond .*\(L - 1, W, 3\).*got shape \(4, 0\)"),
    ],
)
def test_a_missing_bond_axis_is_refused_naming_the_rule(shp, lattice, match):
    with pytest.raises(ValueError, match=r"^density must have " + match):
        jaxshear.find_band(np.zeros(shp), lattice, "bond")


@pytest.mark.parametrize(
    ("lattice", "shp", "start", "end"),
    [("square", (2, 10), 0, 5), ("square", (4, 9), 1, 6), ("tilted", (3, 12), 0, 6)],
)
def test_an_end_row_out_of_reach_is_refused(lattice, shp, start, end):
    # no path joins the two rows: the result was the fixed start's sentinel (inf or 2**62)
    for dtype in (np.float64, np.int64):
        field = np.ones(shp, dtype)
        assert exact_optimum(field, lattice, "site", "min", start, end) is None
        with pytest.raises(ValueError, match=rf"^end_row must be reachable .*got {end}"):
            jaxshear.find_band(field, lattice, start_row=start, end_row=end)
    # the farthest reachable rows are accepted
    far = (start + shp[0] - 1) % shp[1]
    check_exact(np.ones(shp, np.int64), lattice, "site", "min", start, far)


# --- (c) the bound is sharp: at it accepted and exact, one past it refused -----------------
@pytest.mark.parametrize(
    ("lattice", "disorder", "start", "end"),
    [("square", "site", None, None), ("tilted", "bond", None, None),
     ("square", "bond", 1, None), ("tilted", "site", 2, 4)],
)  # fmt: skip
def test_values_at_the_bound_are_exact_and_one_past_it_refused(lattice, disorder, start, end):
    shp = shape(lattice, disorder)
    cells = 5 if disorder == "site" else 4
    top = largest_admitted(cells, start is not None)
    kw = {"start_row": start, "end_row": end}
    signs = np.random.default_rng(7).choice([-1, 1], size=shp)
    for field in (np.full(shp, top), np.full(shp, -top), signs * top):
        for objective in ("min", "max"):
            check_exact(field.astype(np.int64), lattice, disorder, objective, start, end)
    assert jaxshear.find_band(np.full(shp, top), lattice, disorder, **kw).energy == cells * top
    limit = "2**61" if start is not None else "2**63"
    for field in (np.full(shp, top + 1), np.full(shp, -(top + 1))):
        with pytest.raises(ValueError, match=rf"< {limit.replace('*', '[*]')}.*= {top + 1},"):
            jaxshear.find_band(field.astype(np.int64), lattice, disorder, **kw)


def test_simulations_and_scenes_refuse_an_end_row_out_of_reach():
    with pytest.raises(
        ValueError, match=r"^end_row must be reachable from start_row 0 in L - 1 = 1"
    ):
        jaxshear.simulate(
            jaxshear.model("square", "site", length=2, width=10, start_row=0, end_row=5), steps=1
        )
