"""Two-sided normal tolerance factors.

Truth: the tables of ISO 16269-6:2014 Annex F (exact factors, rounded *up* at the fourth
decimal, the column of one sample m = 1), the worked example of the NIST/SEMATECH
e-Handbook 7.2.6.3 (Howe's approximation), and a Monte Carlo of normal draws whose
population coverage is known in closed form.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from diagnostics.errors import BaselineError
from diagnostics.tolerance import ToleranceSpec, howe_factor, tolerance_factor

#: (n, coverage p, confidence γ, k) from ISO 16269-6:2014 Tables F.1-F.9, m = 1.
ISO_16269_6 = [
    (2, 0.90, 0.90, 15.5124),
    (8, 0.90, 0.90, 2.7542),
    (3, 0.95, 0.90, 6.8233),
    (4, 0.99, 0.90, 6.3722),
    (8, 0.99, 0.90, 4.2707),
    (2, 0.90, 0.95, 31.0923),
    (8, 0.90, 0.95, 3.1561),
    (5, 0.95, 0.95, 5.0769),
    (10, 0.95, 0.95, 3.3935),
    (3, 0.99, 0.95, 12.6472),
    (9, 0.99, 0.95, 4.6329),
    (17, 0.99, 0.95, 3.7606),
    (100, 0.99, 0.95, 2.9356),
    (4, 0.90, 0.99, 9.4162),
    (2, 0.95, 0.99, 182.7201),
    (7, 0.99, 0.99, 7.1908),
]


class TestToleranceFactor:
    @pytest.mark.parametrize(("n", "p", "g", "k"), ISO_16269_6)
    def test_iso_16269_6_tables(self, n: int, p: float, g: float, k: float) -> None:
        got = tolerance_factor(n, coverage=p, confidence=g)
        # the table rounds up at the fourth decimal
        assert k - 1e-4 < got <= k + 1e-9

    def test_defaults_are_p099_g095(self) -> None:
        assert tolerance_factor(9) == tolerance_factor(9, coverage=0.99, confidence=0.95)
        assert ToleranceSpec().factor(9) == tolerance_factor(9)

    def test_large_n_tends_to_the_normal_quantile(self) -> None:
        z = stats.norm.ppf(0.995)
        assert tolerance_factor(1e6) == pytest.approx(z, rel=2e-3)

    @pytest.mark.parametrize("bad", [0.0, 1.0, -0.1, 1.5, math.nan])
    def test_bad_coverage_refused(self, bad: float) -> None:
        with pytest.raises(BaselineError, match="coverage"):
            tolerance_factor(5, coverage=bad)
        with pytest.raises(BaselineError, match="confidence"):
            ToleranceSpec(confidence=bad)

    def test_too_few_degrees_of_freedom_refused(self) -> None:
        with pytest.raises(BaselineError, match="degree of freedom"):
            tolerance_factor(1)
        with pytest.raises(BaselineError, match="positive"):
            tolerance_factor(0)


class TestHoweFactor:
    def test_nist_handbook_example(self) -> None:
        # NIST/SEMATECH e-Handbook 7.2.6.3: N = 43, p = 0.90, γ = 0.99 -> k2 = 2.2173
        assert howe_factor(43, coverage=0.90, confidence=0.99) == pytest.approx(2.2173, abs=1e-4)

    def test_close_to_exact_for_moderate_n(self) -> None:
        for n in (10, 20, 50):
            assert howe_factor(n) == pytest.approx(tolerance_factor(n), rel=0.01)


class TestMonteCarloCoverage:
    """Draw n normal records, build mean ± k·s, and read its true coverage in closed form."""

    @pytest.mark.parametrize(("n", "p", "g"), [(3, 0.99, 0.95), (4, 0.99, 0.95), (5, 0.95, 0.90)])
    def test_confidence_of_covering_p(self, n: int, p: float, g: float) -> None:
        rng = np.random.default_rng(1969)
        trials = 6000
        x = rng.normal(3.0, 2.0, size=(trials, n))
        mean, s = x.mean(axis=1), x.std(axis=1, ddof=1)
        k = tolerance_factor(n, coverage=p, confidence=g)
        covered = stats.norm.cdf(mean + k * s, 3.0, 2.0) - stats.norm.cdf(mean - k * s, 3.0, 2.0)
        hit = float(np.mean(covered >= p))
        # binomial standard error of the fraction, 4 sigma
        assert abs(hit - g) < 4.0 * math.sqrt(g * (1.0 - g) / trials)

    def test_min_max_of_four_records_covers_far_less(self) -> None:
        rng = np.random.default_rng(7)
        x = rng.normal(size=(6000, 4))
        covered = stats.norm.cdf(x.max(axis=1)) - stats.norm.cdf(x.min(axis=1))
        assert float(np.mean(covered)) == pytest.approx(0.6, abs=0.01)  # E = (n-1)/(n+1)
        assert float(np.mean(covered >= 0.99)) < 0.01


class TestPooledDegreesOfFreedom:
    """A spread pooled over S groups: the mean of each group rests on its own n records, the standard
    deviation on ν = N − S degrees of freedom; the factor is Odeh's k(n, ν, p, γ) with that ν.

    Truth: a Monte Carlo of S groups of n normal records with a common σ and their own means (the
    coverage of each group's interval read in closed form), and the two closed-form limits — σ known
    (ν → ∞): k = r(z_{(1+γ)/2} / sqrt(n)) with Φ(d + r) − Φ(d − r) = p; the mean known (n → ∞):
    k = z_{(1+p)/2} sqrt(ν / χ²_{1−γ, ν}).
    """

    def test_monte_carlo_coverage_of_a_pooled_spread(self) -> None:
        rng = np.random.default_rng(2026)
        groups, n, p, g, trials = 5, 4, 0.99, 0.95, 4000
        nu = groups * (n - 1)
        k = tolerance_factor(n, coverage=p, confidence=g, dof=nu)
        means = rng.uniform(-5.0, 5.0, size=groups)  # each speed its own level
        x = rng.normal(means[None, :, None], 1.5, size=(trials, groups, n))
        centre = x.mean(axis=2)
        s = np.sqrt(np.sum((x - centre[..., None]) ** 2, axis=(1, 2)) / nu)[:, None]
        covered = (stats.norm.cdf(centre + k * s, means, 1.5) - stats.norm.cdf(centre - k * s, means, 1.5))
        hit = float(np.mean(covered[:, 0] >= p))  # one group's interval, as the band at one speed
        assert abs(hit - g) < 4.0 * math.sqrt(g * (1.0 - g) / trials)
        # the plain per-group factor k(4, 3) = 8.22 would cover far more often than stated
        assert tolerance_factor(n, coverage=p, confidence=g) > 1.9 * k

    def test_known_sigma_limit(self) -> None:
        n, p, g = 4, 0.99, 0.95
        d = stats.norm.ppf(0.5 * (1.0 + g)) / math.sqrt(n)
        from scipy.optimize import brentq

        r = brentq(lambda r: stats.norm.cdf(d + r) - stats.norm.cdf(d - r) - p, 0.1, 10.0)
        # ν = 1e4: s is then within 1.4 % of σ (the quadrature of the coverage integral resolves the
        # χ² tail up to about there)
        assert tolerance_factor(n, coverage=p, confidence=g, dof=1e4) == pytest.approx(r, rel=1e-3)
        assert tolerance_factor(n, coverage=p, confidence=g, dof=100) > tolerance_factor(n, dof=1e3) > r

    @pytest.mark.parametrize("nu", [5, 15, 40])
    def test_known_mean_limit(self, nu: int) -> None:
        p, g = 0.99, 0.95
        want = stats.norm.ppf(0.5 * (1.0 + p)) * math.sqrt(nu / stats.chi2.ppf(1.0 - g, nu))
        assert tolerance_factor(1e7, coverage=p, confidence=g, dof=nu) == pytest.approx(want, rel=1e-3)

    def test_twenty_records_at_five_speeds(self) -> None:
        # 4 records at each of 5 speeds: ν = 15 instead of 3, k from 8.22 to 4.13 (p = 0.99, γ = 0.95)
        assert tolerance_factor(4, dof=3) == pytest.approx(8.2207, abs=1e-4)
        assert tolerance_factor(4, dof=15) == pytest.approx(4.1323, abs=1e-3)
        # Howe's approximation, the NIST formula with the pooled ν, agrees to 0.2 % here
        assert howe_factor(4, dof=15) == pytest.approx(tolerance_factor(4, dof=15), rel=2e-3)
