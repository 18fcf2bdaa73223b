"""Rates of a campaign with their confidence bounds: false alarms per hour and detection rates.

False alarms are counted as a Poisson process over the fault-free flight time, detections as
independent trials of a binomial; both bounds are exact (one-sided, at ``confidence``), from scipy's
χ² and β quantiles.
"""

from __future__ import annotations

import math

from scipy.stats import beta, chi2


def false_alarm_rate(alarms: int, hours: float, confidence: float = 0.95) -> tuple[float, float]:
    """False alarms per hour and its one-sided upper confidence bound (Poisson, exact).

    Parameters
    ----------
    alarms : int
        False alarms counted, k >= 0.
    hours : float
        Fault-free flight time they were counted over, T, h.
    confidence : float
        Level of the bound, in (0, 1).

    Returns
    -------
    rate, upper : float
        k / T and χ²(confidence; 2(k + 1)) / (2 T), per hour: 0 alarms in T hours give about 3.0 / T
        at 95 %. Without any time (T <= 0), NaN and infinity: nothing is known.
    """
    if hours <= 0.0:
        return math.nan, math.inf
    return alarms / hours, float(chi2.ppf(confidence, 2 * (alarms + 1))) / (2.0 * hours)


def detection_rate(detected: int, runs: int, confidence: float = 0.95) -> tuple[float, float]:
    """Fraction of runs that detected, and its one-sided lower confidence bound (Clopper-Pearson).

    Parameters
    ----------
    detected : int
        Runs that detected, 0 <= k <= n.
    runs : int
        Runs, n.
    confidence : float
        Level of the bound, in (0, 1).

    Returns
    -------
    rate, lower : float
        k / n and the β(1 - confidence; k, n - k + 1) quantile (0 for k = 0): n detections in n runs
        give (1 - confidence)^(1/n) at least. Without runs, NaN and 0.
    """
    if runs <= 0:
        return math.nan, 0.0
    lower = 0.0 if detected == 0 else float(beta.ppf(1.0 - confidence, detected, runs - detected + 1))
    return detected / runs, lower
