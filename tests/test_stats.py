"""Intervals, paired tests and power statements against published values and exact references."""

import random

import pytest
from scipy.stats import binomtest

from vergnet.stats import (
    binomial_two_sided_p,
    mcnemar_detectable_difference,
    paired_comparison,
    spread,
    unpaired_detectable_difference,
    wilson_interval,
)


def test_wilson_matches_published_example():
    # Newcombe (1998), "Two-sided confidence intervals for the single proportion", 81/263.
    low, high = wilson_interval(81, 263)
    assert low == pytest.approx(0.2553, abs=1e-4) and high == pytest.approx(0.3662, abs=1e-4)


def test_wilson_edges_and_errors():
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    assert wilson_interval(0, 0) == (0.0, 1.0)
    lo, hi = wilson_interval(15, 30)  # symmetric around 1/2, the "about ±18 points" of 30 images
    assert lo + hi == pytest.approx(1.0) and hi - 0.5 == pytest.approx(0.1685, abs=1e-4)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(11, 10)


def test_newcombe_paired_interval_matches_published_example():
    # Newcombe (1998), Statistics in Medicine 17:2635, Table II example (a): 36, 12, 2, 0.
    a = [1] * 36 + [1] * 12 + [0] * 2
    b = [1] * 36 + [0] * 12 + [1] * 2
    c = paired_comparison(a, b)
    assert (c.both, c.only_a, c.only_b, c.neither) == (36, 12, 2, 0)
    assert c.difference == pytest.approx(0.2)
    assert c.interval[0] == pytest.approx(0.0569, abs=1e-4)
    assert c.interval[1] == pytest.approx(0.3404, abs=1e-4)
    assert c.p_value == pytest.approx(binomtest(2, 14, 0.5).pvalue)


@pytest.mark.parametrize(
    "k, n", [(0, 0), (0, 5), (3, 10), (7, 10), (12, 40), (50, 100), (700, 1500), (1000, 2000)]
)  # 1500, 2000: past a float's 2**1023
def test_exact_mcnemar_equals_scipy_binomial_test(k, n):
    expected = 1.0 if n == 0 else binomtest(k, n, 0.5).pvalue
    assert binomial_two_sided_p(k, n) == pytest.approx(expected, rel=1e-12)


def test_paired_comparison_is_antisymmetric_and_identical_runs_show_no_difference():
    rng = random.Random(0)
    a = [rng.random() < 0.6 for _ in range(200)]
    b = [rng.random() < 0.5 for _ in range(200)]
    ab, ba = paired_comparison(a, b), paired_comparison(b, a)
    assert ab.difference == pytest.approx(-ba.difference)
    assert ab.interval[0] == pytest.approx(-ba.interval[1])
    assert ab.p_value == pytest.approx(ba.p_value)
    same = paired_comparison(a, a)
    assert (
        same.difference == 0 and same.p_value == 1.0 and same.interval[0] <= 0 <= same.interval[1]
    )
    with pytest.raises(ValueError, match="same items"):
        paired_comparison(a, b[:-1])


def test_paired_interval_coverage_is_near_nominal():
    # Two correlated models (80 % / 70 %), 100 images: the 95 % interval holds the truth ~95 %.
    rng = random.Random(1)
    hits, reps = 0, 800
    for _ in range(reps):
        a, b = [], []
        for _ in range(100):
            u = rng.random()
            a.append(u < 0.8)
            b.append(u < 0.7 if rng.random() < 0.7 else rng.random() < 0.7)
        lo, hi = paired_comparison(a, b).interval
        hits += lo <= 0.1 <= hi
    assert 0.92 <= hits / reps <= 0.985


def test_spread():
    s = spread([0.5, 0.6, 0.7])
    assert s.mean == pytest.approx(0.6) and s.std == pytest.approx(0.1) and s.n == 3
    assert s.describe() == "60.0 ± 10.0 (n=3)"
    assert spread([0.4]).describe() == "40.0 (n=1)" and spread([]).n == 0


def test_mcnemar_detectable_difference_has_the_stated_power():
    # Simulate the exact McNemar test at the detectable difference: it rejects ~80 % of the time.
    n, psi = 300, 0.2
    d = mcnemar_detectable_difference(n, psi)
    assert 0 < d < psi
    rng = random.Random(2)
    p_only_a, p_only_b = (psi + d) / 2, (psi - d) / 2
    rejections, reps = 0, 600
    for _ in range(reps):
        only_a = only_b = 0
        for _ in range(n):
            u = rng.random()
            only_a += u < p_only_a
            only_b += p_only_a <= u < p_only_a + p_only_b
        rejections += binomial_two_sided_p(only_a, only_a + only_b) < 0.05
    assert 0.70 <= rejections / reps <= 0.88
    assert mcnemar_detectable_difference(4 * n, psi) == pytest.approx(d / 2, rel=0.15)
    assert mcnemar_detectable_difference(3, 0.1) == float("inf")


def test_unpaired_detectable_difference():
    # (1.96 + 0.8416) * sqrt(2 * 0.25 / 100) = 0.198
    assert unpaired_detectable_difference(100) == pytest.approx(0.198, abs=1e-3)
