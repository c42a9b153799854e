"""Durations in bounded memory: a fixed-bin logarithmic histogram, so an endless loop keeps its timing
statistics (p50, p99, p99.9, max) in the same few kilobytes after a minute or a day.

Bin i holds the durations in [LOW·RATIO^i, LOW·RATIO^(i+1)) s; a percentile is reported as the geometric
middle of the bin holding the order statistic at its rank, clipped to the smallest and largest duration seen,
so it lies within a factor √RATIO (0.5 %) of that order statistic: of the percentile itself wherever the
two order statistics about the rank share a bin (with thousands of steps, everywhere but in a sparse tail).
The maximum is exact.
"""
from __future__ import annotations

import math

LOW = 1e-7
"""s: the lower edge of the first bin (shorter durations are counted in it)."""
HIGH = 1e3
"""s: the upper edge of the last bin (longer durations are counted in it; the maximum stays exact)."""
RATIO = 1.01
"""The ratio of a bin's upper to its lower edge: a reported percentile is within √RATIO − 1 = 0.5 % of its
order statistic."""
BINS = math.ceil(math.log(HIGH / LOW) / math.log(RATIO))
"""2 315 bins (a list of counts of about 18 KB)."""
_SCALE = 1.0 / math.log(RATIO)


class DurationHistogram:
    """Durations (s) counted in logarithmic bins; ``count``, ``max`` and percentiles in bounded memory."""

    def __init__(self) -> None:
        self.counts = [0] * BINS
        self.count = 0
        self.min = math.inf
        """s, the shortest duration added (inf before any)"""
        self.max = 0.0
        """s, the longest duration added (0 before any)"""

    def add(self, duration: float) -> None:
        """Count one duration (s)."""
        index = int(math.log(duration / LOW) * _SCALE) if duration > LOW else 0
        self.counts[min(index, BINS - 1)] += 1
        self.count += 1
        self.min = min(self.min, duration)
        self.max = max(self.max, duration)

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile (0–100) in s, to 0.5 % (see the module); 0 without any duration. The rank
        is numpy's default (linear) one, (count − 1)·q/100, rounded to the nearest order statistic."""
        if not self.count:
            return 0.0
        rank = round((self.count - 1) * q / 100.0)
        seen = 0
        for index, number in enumerate(self.counts):
            seen += number
            if seen > rank:
                middle = LOW * RATIO ** (index + 0.5)
                return min(max(middle, self.min), self.max)
        return self.max

    def percentiles_ms(self, name: str) -> dict[str, float]:
        """``<name>_p50_ms``, ``_p99_ms``, ``_p999_ms`` (99.9 %) and ``_max_ms`` in ms (all 0 without any)."""
        return {f'{name}_p50_ms': self.percentile(50) * 1e3, f'{name}_p99_ms': self.percentile(99) * 1e3,
                f'{name}_p999_ms': self.percentile(99.9) * 1e3, f'{name}_max_ms': self.max * 1e3}
