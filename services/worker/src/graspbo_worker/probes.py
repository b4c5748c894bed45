"""Closest distances of the hand's links to an obstacle, queried as cheaply as is safe.

A :class:`Probe` asks PyBullet for one link's (or the whole hand's) closest distance to one
obstacle: the object, or the rest of the hand (every link but the probed one and those
joined to it, e.g. :data:`graspbo_worker.hands.barrett.ADJACENT_LINKS`). A concave mesh
answers with one point per triangle within the query radius, and those points are what
costs; so the radius starts just above a guess of the distance and grows by
``radii.growth`` while nothing answers, up to ``radii.max_m`` (then all that is known is
``d >= radii.max_m``). A probe may carry a free lower bound of its distance (a link's
bounding box against the object's): while that bound exceeds the query radius, PyBullet is
not asked at all; and a concave object's convex hull, whose distance bounds the mesh's from
below at the cost of one point.

A :class:`Track` follows one probe along a motion parameterised by ``q`` (a joint angle in
radians, or a translation in metres) whose points move at most ``speed`` per unit of ``q``:
a distance ``d`` measured at ``q0`` bounds it at ``q`` by ``d - speed |q - q0|``. That lower
bound lets a closing finger skip the query of a link that cannot be the nearer one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

from graspbo_worker import closure
from graspbo_worker._pybullet import DISTANCE

__all__ = ["FAR_QUERY_RADIUS_M", "HULL_NEAR_M", "Probe", "Track", "conservative_step", "nearest"]

HULL_NEAR_M = 0.002
# Radius for queries that answer with one point (primitives, convex hulls): far out is cheap
# there, and an exact far distance is a long safe step.
FAR_QUERY_RADIUS_M = 0.1


class Probe:
    """Closest distance of hand link ``link`` (-1 = palm; ``None`` = the whole hand) to
    ``obstacle``: a body, or the hand itself for self-collision, where ``targets`` lists the
    links to measure against (pair by pair)."""

    def __init__(
        self,
        client: int,
        hand: int,
        link: int | None,
        obstacle: int,
        targets: Iterable[int] = (),
        bound: Callable[[], float] | None = None,
        radii: closure.QueryRadii = closure.DEFAULT_RADII,
        hull: int | None = None,
    ) -> None:
        self.client = client
        self.hand = hand
        self.link = link
        self.obstacle = obstacle
        self.targets = tuple(targets)
        self.is_self = obstacle == hand
        self.bound = bound
        self.radii = radii
        self.hull = hull

    def distance(self, guess: float, upper: float = math.inf) -> tuple[float, bool]:
        """``(d, exact)``; ``exact`` is False when ``d`` is only a lower bound (nothing
        answered within the largest radius, or the free bound was enough).

        ``guess`` sets the first query radius; ``upper``, a distance known not to be
        exceeded, the second: an empty query costs as much as a short answer on a fine mesh,
        so after one miss the radius goes straight to where an answer is certain.
        """
        import pybullet as pb

        top = self.radii.max_m
        kwargs = {} if self.link is None else {"linkIndexA": self.link}
        if self.is_self:
            # Primitives: one point per pair, cheap at any radius.
            d = top
            for target in self.targets:
                for p in pb.getClosestPoints(
                    self.hand, self.hand, top, linkIndexB=target, physicsClientId=self.client,
                    **kwargs,
                ):  # fmt: skip
                    d = min(d, p[DISTANCE])
            return d, d < top
        if self.bound is not None:
            lower = self.bound()
            if lower >= top:
                return lower, False
        if self.hull is not None:
            # One GJK point against the convex hull: while it is clear of the link by
            # HULL_NEAR_M, that distance is the bound and the mesh (one point per triangle)
            # is not asked.
            lower = FAR_QUERY_RADIUS_M
            for p in pb.getClosestPoints(
                self.hand, self.hull, lower, physicsClientId=self.client, **kwargs
            ):
                lower = min(lower, p[DISTANCE])
            if lower >= HULL_NEAR_M:
                return lower, False
        radius = min(max(1.15 * guess + 2e-4, self.radii.min_m), top)
        missed = False
        while True:
            points = pb.getClosestPoints(
                self.hand, self.obstacle, radius, physicsClientId=self.client, **kwargs
            )
            if points:
                d = min(p[DISTANCE] for p in points)
                return d, True
            if radius >= top:
                return top, False
            grown = self.radii.growth * radius
            if not missed and upper < top:
                grown = max(grown, 1.02 * upper + 1e-4)
            missed = True
            radius = min(grown, top)


class Track:
    """What is known of one probe's distance along a motion (parameter ``q``)."""

    def __init__(self, probe: Probe, speed: float) -> None:
        self.probe = probe
        self.speed = speed
        self.q = 0.0
        self.d = -math.inf  # unknown: no bound yet
        self.exact = False
        self._previous: tuple[float, float] | None = None

    def measure(self, q: float) -> None:
        upper = self.d + self.speed * abs(q - self.q) if self.exact else math.inf
        d, exact = self.probe.distance(self._guess(q), upper)
        if self.exact and exact:
            self._previous = (self.q, self.d)
        elif not exact:
            self._previous = None
        self.q, self.d, self.exact = q, d, exact

    def restart(self, speed: float) -> Track:
        """The same probe and distances under another motion (a different speed)."""
        track = Track(self.probe, speed)
        track.q, track.d, track.exact = self.q, self.d, self.exact
        return track

    def lower_bound(self, q: float) -> float:
        return self.d - self.speed * abs(q - self.q)

    def safe_lower_bound(self, q: float, target: float) -> float:
        return (self.lower_bound(q) - target) / self.speed

    def safe(self, target: float) -> float:
        return (self.d - target) / self.speed

    def _guess(self, q: float) -> float:
        if not self.exact:
            # Nothing answered last time: most likely nothing is near now either, and an
            # empty query at the full radius is cheap.
            return closure.QUERY_RADIUS_M if self.d > 0 else 0.0
        if self._previous is not None and self._previous[0] != self.q:
            q0, d0 = self._previous
            slope = (self.d - d0) / (self.q - q0)
            return max(self.d + slope * (q - self.q), self.lower_bound(q), 0.0)
        return max(self.d, 0.0)


def nearest(tracks: list[Track], q: float, target: float) -> tuple[Track, float]:
    """Measure at ``q`` the tracks that could be the nearest (by their lower bounds, nearest
    first) and return the nearest with its safe step; the others keep a valid lower bound,
    which keeps conservative advancement safe."""
    order = sorted(tracks, key=lambda t: t.safe_lower_bound(q, target))
    best = order[0]
    best.measure(q)
    best_safe = best.safe(target)
    for track in order[1:]:
        if track.safe_lower_bound(q, target) >= best_safe:
            break
        track.measure(q)
        if track.safe(target) < best_safe:
            best, best_safe = track, track.safe(target)
    return best, best_safe


def conservative_step(
    tracks: list[Track], q: float, target: float, binding: dict[float, Track]
) -> tuple[float, float, bool]:
    """One conservative-advancement answer for :func:`closure.first_contact`. It is marked
    exact (secant steps allowed) only when the nearest track is the one that was nearest at
    the previous ``q``: a secant through two different links' distances extrapolates
    nothing and could step through a thin part of the object. ``binding`` records, per
    ``q`` asked, the track that was nearest there (the one a stop is blamed on)."""
    best, step = nearest(tracks, q, target)
    # Dicts keep insertion order: the last entry is the previous q's.
    previous = next(reversed(binding.values()), None)
    binding[q] = best
    return step, best.d - target, best.exact and previous is best
