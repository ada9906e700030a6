"""Reading the service's ``/metrics`` (Prometheus text format) from a script.

:func:`parse` gives the counters, gauges and histograms by name; a :class:`Histogram` can be
subtracted from a later one of the same series (``after - before``) to describe just what
happened in between — how the service benchmark measures the loop in each phase — and
answers quantiles the way Prometheus' ``histogram_quantile`` does (linear inside a bucket)
plus the exact share of observations above any bucket bound (``share_above(0.005)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from prometheus_client.parser import text_string_to_metric_families


@dataclass(frozen=True, slots=True)
class Histogram:
    """Cumulative bucket counts by upper bound (seconds), with ``+Inf`` last."""

    bounds: tuple[float, ...]
    counts: tuple[float, ...]
    total: float
    sum: float

    def __sub__(self, before: Histogram) -> Histogram:
        if self.bounds != before.bounds:
            raise ValueError("histogram: buckets differ, cannot subtract")
        return Histogram(
            self.bounds,
            tuple(a - b for a, b in zip(self.counts, before.counts, strict=True)),
            self.total - before.total,
            self.sum - before.sum,
        )

    def quantile(self, q: float) -> float:
        """The ``q`` (0..1) quantile, linear within its bucket; NaN when empty."""
        if self.total <= 0:
            return math.nan
        rank = q * self.total
        lower_bound, lower_count = 0.0, 0.0
        for bound, count in zip(self.bounds, self.counts, strict=True):
            if count >= rank:
                if math.isinf(bound):
                    return lower_bound  # beyond the last finite bucket: its bound is all we know
                width = count - lower_count
                share = (rank - lower_count) / width if width > 0 else 1.0
                return lower_bound + (bound - lower_bound) * share
            lower_bound, lower_count = bound, count
        return lower_bound

    def share_above(self, bound: float) -> float:
        """Exact fraction of observations above ``bound``, which must be a bucket bound."""
        if bound not in self.bounds:
            raise ValueError(f"bound: {bound} is not one of the buckets {self.bounds}")
        if self.total <= 0:
            return math.nan
        below = self.counts[self.bounds.index(bound)]
        return (self.total - below) / self.total

    @property
    def mean(self) -> float:
        return self.sum / self.total if self.total > 0 else math.nan


@dataclass(slots=True)
class Metrics:
    """Plain samples (``values[name]``, label-less only) and histograms by family name."""

    values: dict[str, float] = field(default_factory=dict)
    histograms: dict[str, Histogram] = field(default_factory=dict)

    def value(self, name: str, default: float = 0.0) -> float:
        return self.values.get(name, default)


def parse(text: str) -> Metrics:
    """Parse Prometheus text exposition into :class:`Metrics`."""
    out = Metrics()
    for family in text_string_to_metric_families(text):
        if family.type == "histogram":
            buckets: list[tuple[float, float]] = []
            total = summed = 0.0
            for sample in family.samples:
                if sample.name.endswith("_bucket"):
                    buckets.append((float(sample.labels["le"]), float(sample.value)))
                elif sample.name.endswith("_count"):
                    total = float(sample.value)
                elif sample.name.endswith("_sum"):
                    summed = float(sample.value)
            buckets.sort()
            out.histograms[family.name] = Histogram(
                tuple(b for b, _ in buckets), tuple(c for _, c in buckets), total, summed
            )
            continue
        for sample in family.samples:
            if not sample.labels:
                out.values[sample.name] = float(sample.value)
    return out
