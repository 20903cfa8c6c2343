"""Statistics for results a reviewer accepts: intervals, paired tests, seed spreads, power.

Every accuracy the framework prints is a proportion of ``n`` test images (or robot trials), so it
comes with a Wilson score interval; two models scored on the *same* images are compared with the
exact McNemar test on the discordant pairs, and the difference of their accuracies gets Newcombe's
score interval for paired proportions (his method 10), which stays inside [-1, 1] and behaves at
0 % and 100 %, unlike the Wald interval. Only the standard library: no numpy, no scipy.

References: Wilson (1927), JASA 22:209; Newcombe (1998), Statistics in Medicine 17:2635 (method
10); McNemar (1947), exact form = two-sided binomial test of b successes in b + c at p = 1/2;
Connor (1987), Biometrics 43:207 (sample size / detectable difference of the McNemar test).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from statistics import NormalDist

CONFIDENCE = 0.95  # every interval in the project, unless a caller asks for another


def _z(confidence: float) -> float:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    return NormalDist().inv_cdf(0.5 + confidence / 2.0)


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval ``(low, high)`` of a proportion ``successes / n``, both in [0, 1].

    ``n = 0`` carries no information: the interval is the whole range (0, 1).
    """
    if n < 0 or successes < 0 or successes > n:
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if n == 0:
        return 0.0, 1.0
    z = _z(confidence)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # Clamp float rounding at the ends (0/n and n/n give exactly 0 and 1 in exact arithmetic).
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def binomial_two_sided_p(k: int, n: int) -> float:
    """Exact two-sided p-value of ``k`` successes in ``n`` trials at p = 1/2 (doubled smaller tail)."""
    if n == 0:
        return 1.0
    k = min(k, n - k)
    # integers throughout: 2.0**n overflows a float from n = 1024 (pooled seeds reach that)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2**n
    return min(1.0, 2.0 * tail)


@dataclass(frozen=True)
class PairedComparison:
    """Model A against model B on the same ``n`` items (images or trials).

    ``both`` / ``only_a`` / ``only_b`` / ``neither`` count the items each got right; ``difference``
    is accuracy A - accuracy B (a fraction) with its ``interval`` (Newcombe method 10) and
    ``p_value`` the exact McNemar test on ``only_a`` vs ``only_b``.
    """

    n: int
    both: int
    only_a: int
    only_b: int
    neither: int
    accuracy_a: float
    accuracy_b: float
    difference: float
    interval: tuple[float, float]
    p_value: float
    confidence: float = CONFIDENCE

    def to_dict(self) -> dict:
        d = asdict(self)
        d["interval"] = list(self.interval)
        return d

    def describe(self, label_a: str = "A", label_b: str = "B") -> str:
        lo, hi = self.interval
        return (
            f"{label_a} - {label_b} = {100 * self.difference:+.1f} points "
            f"[{100 * lo:+.1f}, {100 * hi:+.1f}] ({100 * self.confidence:.0f} % CI), "
            f"exact McNemar p = {self.p_value:.3g} "
            f"(n = {self.n}; only {label_a} right: {self.only_a}, only {label_b} right: {self.only_b})"
        )


def paired_comparison(
    a: Sequence[bool | int], b: Sequence[bool | int], confidence: float = CONFIDENCE
) -> PairedComparison:
    """Compare two per-item outcome lists (same items, same order); see ``PairedComparison``."""
    if len(a) != len(b):
        raise ValueError(f"paired outcomes need the same items: {len(a)} vs {len(b)}")
    n = len(a)
    both = sum(1 for x, y in zip(a, b) if x and y)
    only_a = sum(1 for x, y in zip(a, b) if x and not y)
    only_b = sum(1 for x, y in zip(a, b) if y and not x)
    neither = n - both - only_a - only_b
    if n == 0:
        return PairedComparison(0, 0, 0, 0, 0, 0.0, 0.0, 0.0, (-1.0, 1.0), 1.0, confidence)
    p1, p2 = (both + only_a) / n, (both + only_b) / n
    l1, u1 = wilson_interval(both + only_a, n, confidence)
    l2, u2 = wilson_interval(both + only_b, n, confidence)
    # Newcombe's phi: the correlation of the two outcomes; 0 when a margin is empty.
    margins = (both + only_a) * (only_b + neither) * (both + only_b) * (only_a + neither)
    phi = (both * neither - only_a * only_b) / math.sqrt(margins) if margins else 0.0
    d = p1 - p2
    low = d - math.sqrt(max(0.0, (p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2))
    high = d + math.sqrt(
        max(0.0, (p2 - l2) ** 2 - 2 * phi * (p2 - l2) * (u1 - p1) + (u1 - p1) ** 2)
    )
    p = binomial_two_sided_p(only_a, only_a + only_b)
    return PairedComparison(
        n, both, only_a, only_b, neither, p1, p2, d, (max(-1.0, low), min(1.0, high)), p, confidence
    )


@dataclass(frozen=True)
class Spread:
    """Repeated runs of one configuration (e.g. seeds): mean, sample std (ddof = 1), n, values."""

    mean: float
    std: float
    n: int
    values: tuple[float, ...]

    def describe(self, scale: float = 100.0, digits: int = 1) -> str:
        """``"61.3 ± 2.1 (n=3)"``; a single run shows without the ± part."""
        if self.n == 0:
            return "–"
        if self.n == 1:
            return f"{scale * self.mean:.{digits}f} (n=1)"
        return f"{scale * self.mean:.{digits}f} ± {scale * self.std:.{digits}f} (n={self.n})"


def spread(values: Iterable[float]) -> Spread:
    """Mean and sample standard deviation of repeated runs (std is 0 for one run, NaN for none)."""
    vals = tuple(float(v) for v in values)
    n = len(vals)
    if n == 0:
        return Spread(float("nan"), float("nan"), 0, ())
    mean = sum(vals) / n
    std = math.sqrt(sum((v - mean) ** 2 for v in vals) / (n - 1)) if n > 1 else 0.0
    return Spread(mean, std, n, vals)


def mcnemar_detectable_difference(
    n: int, discordant_fraction: float, alpha: float = 0.05, power: float = 0.8
) -> float:
    """Smallest accuracy difference the McNemar test detects on ``n`` paired items.

    Connor (1987): ``n = (z_a sqrt(psi) + z_b sqrt(psi - d^2))^2 / d^2`` with ``psi`` the fraction
    of items on which the two models disagree; solved here for ``d`` (a fraction, in (0, psi]).
    Two models that disagree on ``psi`` of the images can differ by at most ``psi``.
    """
    if n <= 0:
        raise ValueError(f"n must be positive, got {n}")
    if not 0.0 < discordant_fraction <= 1.0:
        raise ValueError(f"discordant_fraction must be in (0, 1], got {discordant_fraction}")
    za, zb = _z(1.0 - alpha), NormalDist().inv_cdf(power)
    psi = discordant_fraction

    def needed(d: float) -> float:
        return (za * math.sqrt(psi) + zb * math.sqrt(max(0.0, psi - d * d))) ** 2 / (d * d)

    if needed(psi) > n:  # not even the largest possible difference is detectable
        return float("inf")
    lo, hi = 1e-9, psi  # needed() decreases in d: bisect for needed(d) = n
    for _ in range(200):
        mid = (lo + hi) / 2
        if needed(mid) > n:
            lo = mid
        else:
            hi = mid
    return hi


def unpaired_detectable_difference(
    n: int, accuracy: float = 0.5, alpha: float = 0.05, power: float = 0.8
) -> float:
    """Smallest difference two *independent* test sets of ``n`` images each detect (normal test)."""
    if n <= 0:
        raise ValueError(f"n must be positive, got {n}")
    za, zb = _z(1.0 - alpha), NormalDist().inv_cdf(power)
    return (za + zb) * math.sqrt(2 * accuracy * (1 - accuracy) / n)


def mcnemar_sample_size(
    difference: float, discordant_fraction: float, alpha: float = 0.05, power: float = 0.8
) -> float:
    """Paired items the McNemar test needs to detect ``difference`` (Connor 1987; the inverse of
    ``mcnemar_detectable_difference``): ``(z_a sqrt(psi) + z_b sqrt(psi - d^2))^2 / d^2``.

    Not rounded up. ``inf`` when ``difference > discordant_fraction`` (two models that disagree on
    ``psi`` of the items cannot differ by more than ``psi``).
    """
    d, psi = abs(float(difference)), float(discordant_fraction)
    if d == 0.0:
        raise ValueError("difference must be non-zero")
    if not 0.0 < psi <= 1.0:
        raise ValueError(f"discordant_fraction must be in (0, 1], got {psi}")
    if d > psi:
        return float("inf")
    za, zb = _z(1.0 - alpha), NormalDist().inv_cdf(power)
    return (za * math.sqrt(psi) + zb * math.sqrt(max(0.0, psi - d * d))) ** 2 / (d * d)


def unpaired_sample_size(
    difference: float, accuracy: float = 0.5, alpha: float = 0.05, power: float = 0.8
) -> float:
    """Images per test set two *independent* sets need to detect ``difference`` (normal test; the
    inverse of ``unpaired_detectable_difference``). Not rounded up."""
    d = abs(float(difference))
    if d == 0.0:
        raise ValueError("difference must be non-zero")
    za, zb = _z(1.0 - alpha), NormalDist().inv_cdf(power)
    return (za + zb) ** 2 * 2 * accuracy * (1 - accuracy) / (d * d)
