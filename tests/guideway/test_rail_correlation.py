"""The two rails are correlated as asked in every realization, and more closely the longer the profile.

References, independent of the synthesis:

- Bartlett's large-sample variance of a sample correlation coefficient between two jointly
  Gaussian stationary processes with the same spectrum ``S`` and coherence ``rho^2`` at every
  wavelength (Bartlett 1946; Box, Jenkins and Reinsel, *Time Series Analysis*, sec. 11.1)::

      var(rho_hat) = (1 - rho^2)^2 / L * integral_{-inf}^{inf} R(tau)^2 dtau / R(0)^2
                   = (1 - rho^2)^2 pi integral_0^inf S(Omega)^2 dOmega / (L sigma^4)

  (the second line by Parseval, ``S`` one-sided in rad/m), computed here with ``scipy.integrate``;
  it falls like ``1 / L``, so the spread of the realized correlation over seeds falls like
  ``L^-1/2``. The synthesis gives each tile the exact variance (fixed amplitudes), so its sample
  variances fluctuate less than a Gaussian process's; had they no fluctuation at all, the same
  expansion of ``rho_hat = (rho v_A + c_AB sqrt(1 - rho^2)) / sqrt(v_A v_R)`` about the true values
  leaves only the cross-covariance term, ``var = (1 - rho^2)^3 pi integral S^2 / (L sigma^4)``: the
  spread must lie between the two (they agree at ``rho = 0``).
- The bias and spread of a Welch estimate of the magnitude-squared coherence averaged over
  ``n`` independent segments (Carter, Knapp and Nuttall 1973)::

      E[C_hat] ~ C + (1 - C)^2 / n,   var(C_hat) ~ 2 C (1 - C)^2 / n + (1 - C)^4 / n^2

  with ``n`` the number of Welch segments over the variance inflation of 50 %-overlapping Hann
  segments, ``1 + 2 c^2``, ``c = 0.1667`` (Welch 1967), computed with ``scipy.signal.coherence``.

A sum of cosines with one wavenumber per bin shared by the two rails fails both: its realized
correlation has a spread of about 0.06 over seeds whatever the length, and its coherence tends to 1
at every frequency where the bins are finer than Welch's resolution.
"""

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.signal

from maglevsim.guideway import RandomIrregularity
from maglevsim.spectra import spectrum_preset

SPECTRUM = spectrum_preset("german-low")


def bartlett_std(rho, band, length):
    """Bartlett's standard deviation of the sample correlation over ``length`` [m]."""
    w_lo, w_hi = 2 * math.pi / band[1], 2 * math.pi / band[0]
    var, _ = scipy.integrate.quad(SPECTRUM, w_lo, w_hi, limit=200)
    sq, _ = scipy.integrate.quad(lambda w: SPECTRUM(w) ** 2, w_lo, w_hi, limit=200)
    return (1 - rho**2) * math.sqrt(math.pi * sq / (length * var**2))


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.9])
def test_realized_correlation_converges_like_a_gaussian_process(rho):
    band, lengths, n_seeds, step = (8.0, 80.0), np.array([2e3, 8e3, 32e3]), 40, 4.0
    x = np.arange(0.0, lengths[-1], step)
    c = np.empty((n_seeds, lengths.size))
    for seed in range(n_seeds):
        r = RandomIrregularity(SPECTRUM, band, seed=seed, correlation=rho).profile(x)
        for i, length in enumerate(lengths):       # a profile's first metres are those of a shorter one
            n = int(length / step)
            c[seed, i] = np.corrcoef(r[:n, 0], r[:n, 1])[0, 1]
    mean, std = c.mean(axis=0), c.std(axis=0, ddof=1)
    gaussian = np.array([bartlett_std(rho, band, length) for length in lengths])
    exact_variances = gaussian * math.sqrt(1 - rho**2)
    for i, length in enumerate(lengths):
        assert abs(mean[i] - rho) < 4 * std[i] / math.sqrt(n_seeds), f"{length:g} m: mean {mean[i]:.4f}"
        # the relative spread of a 40-sample standard deviation is 11 %: a margin of about 3 of them
        assert 0.7 * exact_variances[i] < std[i] < 1.4 * gaussian[i], \
            f"{length:g} m: spread {std[i]:.4f}, expected {exact_variances[i]:.4f} .. {gaussian[i]:.4f}"
    slope = np.polyfit(np.log(lengths), np.log(std), 1)[0]
    assert -0.75 < slope < -0.3, f"spread ~ L^{slope:.2f}, expected L^-0.5"


def welch_coherence_band(r, step, nperseg, w_lo, w_hi):
    """Mean magnitude-squared coherence of the rails over ``w_lo..w_hi`` [rad/m], its bin count and n."""
    f, coh = scipy.signal.coherence(r[:, 0], r[:, 1], fs=1 / step, window="hann", nperseg=nperseg)
    w = 2 * np.pi * f
    sel = (w >= w_lo) & (w <= w_hi)
    segments = (r.shape[0] - nperseg) // (nperseg // 2) + 1
    return coh[sel].mean(), int(sel.sum()), segments / (1 + 2 * 0.1667**2)


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.9])
def test_band_coherence_at_2_rad_per_m_converges_to_rho_squared(rho):
    # segments of 256 m: bins of 0.025 rad/m, about the spacing of the waves at 2 rad/m (1/92 of 2 rad/m)
    band, step, nperseg = (2.0, 40.0), 0.5, 512
    lengths = [4e3, 16e3, 64e3]
    r_all = RandomIrregularity(SPECTRUM, band, seed=7, correlation=rho).profile(np.arange(0.0, lengths[-1], step))
    target = rho**2
    errors, tolerances = [], []
    for length in lengths:
        r = r_all[:int(length / step)]
        coh, bins, n = welch_coherence_band(r, step, nperseg, 1.75, 2.25)
        expected = target + (1 - target) ** 2 / n
        sd = math.sqrt(2 * target * (1 - target) ** 2 / n + (1 - target) ** 4 / n**2)
        tol = 4 * sd / math.sqrt(max(1.0, bins / 2))       # neighbouring Hann bins share half their power
        assert bins >= 4
        assert abs(coh - expected) < tol, f"{length:g} m, {n:.0f} segments: coherence {coh:.4f}, expected " \
                                          f"{expected:.4f} +- {tol:.4f}"
        errors.append(abs(coh - target))
        tolerances.append(tol)
    # the allowance itself shrinks with the number of segments: 64 km pins the coherence 4 times closer than 4 km
    assert tolerances[-1] < 0.3 * tolerances[0]
    assert errors[-1] < tolerances[0]
