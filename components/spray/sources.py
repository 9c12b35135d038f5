"""Where the spray comes from (B2): super-droplets shed by isolated parcels and splashed up by impacts.

A super-droplet stands for many real drops of one diameter D: it carries their water mass M [kg] (its
multiplicity is M / (ρ_p π D³ / 6)) and moves like one of them. Every function here is numpy on arrays
with the component's random generator; each returns a :class:`Batch` of new droplets.

Shedding (the paper, section 4.2): an isolated parcel sheds once, at its position, with its velocity
plus a Gaussian jitter; the super-droplets carry ``shed_mass_fraction`` of the parcel's water between
them. The stream keeps the parcel (it is computed first and does not feel the spray, algorithm A).

Splash (the plunge pool): a parcel reaching the pool at speed U throws up a share of its water,

    M_splash = splash_mass_fraction · M · max(0, 1 − (U_c / U)²),

the kinetic energy above the threshold speed U_c (below it the water just enters the pool). That water
is split into mm-sized splash drops (gamma-distributed diameters) and a fine mist (log-normal), in
super-droplets of a nominal mass each: the number per impact is M_class / m_nominal rounded up or down
at random so that its expectation is exact (each super-droplet then carries m_nominal). They leave the
impact point at a fraction of U (uniform in [launch_speed_min, launch_speed_max]) at an elevation
uniform in [launch_elevation_min, launch_elevation_max] degrees and an azimuth uniform in [0, 2π). The
splash drops start at the impact point; the mist forms where the thrown-up sheet breaks up, so it
starts where a drop launched the same way would be after ``mist_release_time`` in free flight (and
not below the pool surface), with that drop's velocity. (Released at the impact point, 20 µm mist,
which stops within centimetres, is carried straight back into the pool by the curtain's downdraft:
measured, every mist droplet of the default scene.)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from kegon.framework.core import SimulationError

SHED, SPLASH, MIST = 0, 1, 2  # the droplet kinds


@dataclasses.dataclass
class Batch:
    """New droplets: positions (m, 3) [m], velocities (m, 3) [m s-1], diameters (m,) [m], masses
    (m,) [kg], kinds (m,) int8."""

    position: np.ndarray
    velocity: np.ndarray
    diameter: np.ndarray
    mass: np.ndarray
    kind: np.ndarray

    @classmethod
    def empty(cls) -> Batch:
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0, np.int8))

    def __len__(self) -> int:
        return len(self.mass)

    @classmethod
    def concat(cls, batches) -> Batch:
        batches = [b for b in batches if len(b)]
        if not batches:
            return cls.empty()
        return cls(*(np.concatenate([getattr(b, f.name) for b in batches]) for f in dataclasses.fields(cls)))


def log_normal(rng, m, median, sigma, lo, hi):
    """m diameters [m], log-normal (median, σ of ln D), clipped to [lo, hi]."""
    return np.clip(median * np.exp(sigma * rng.standard_normal(m)), lo, hi)


def gamma(rng, m, mean, shape, lo, hi):
    """m diameters [m], gamma-distributed with this mean and shape, clipped to [lo, hi]."""
    return np.clip(rng.gamma(shape, mean / shape, m), lo, hi)


def single_drop_mass(diameter, rho_p):
    """Mass [kg] of one drop of ``diameter`` [m]."""
    return rho_p * math.pi / 6.0 * np.asarray(diameter) ** 3


def shed(p, rng, position, velocity, parcel_mass) -> Batch:
    """Super-droplets of the newly isolated parcels (rows of ``position``, ``velocity``; ``parcel_mass``
    per row [kg], or None: then each super-droplet is one real drop)."""
    k = p.droplets_per_particle
    m = len(position) * k
    src = np.repeat(np.arange(len(position)), k)
    vel = velocity[src] + p.jitter * rng.standard_normal((m, 3))
    if p.diameter_distribution == "fixed":
        diam = np.full(m, p.diameter)
    else:
        diam = log_normal(rng, m, p.diameter, p.diameter_sigma, p.diameter_min, p.diameter_max)
    if parcel_mass is None:
        mass = single_drop_mass(diam, p.particle_density)
    else:
        mass = np.repeat(np.asarray(parcel_mass, float) * p.shed_mass_fraction / k, k)
    return Batch(position[src].astype(float), vel, diam, mass, np.full(m, SHED, np.int8))


def splash_mass(p, speed, mass):
    """Water thrown up by impacts of ``speed`` [m s-1] and ``mass`` [kg] (arrays)."""
    speed = np.maximum(np.asarray(speed, float), 1e-12)
    return p.splash_mass_fraction * mass * np.clip(1.0 - (p.splash_speed_threshold / speed) ** 2, 0.0, None)


def _counts(rng, water, nominal):
    """Super-droplets per impact: water / nominal rounded at random (the expectation is exact)."""
    x = water / nominal
    return (np.floor(x) + (rng.random(len(x)) < x - np.floor(x))).astype(np.int64)


def _launch(p, rng, impact_position, impact_speed, counts):
    """Positions and launch velocities of the super-droplets of each impact (``counts`` per impact)."""
    src = np.repeat(np.arange(len(counts)), counts)
    m = len(src)
    speed = impact_speed[src] * rng.uniform(p.launch_speed_min, p.launch_speed_max, m)
    elevation = np.radians(rng.uniform(p.launch_elevation_min, p.launch_elevation_max, m))
    azimuth = rng.uniform(0.0, 2.0 * math.pi, m)
    vel = (
        np.stack([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)], axis=1)
        * speed[:, None]
    )
    return impact_position[src].astype(float), vel


def splash(p, rng, impact_position, impact_velocity, impact_mass) -> tuple[Batch, float]:
    """The splash drops and the mist thrown up by this window's impacts; and the water thrown up [kg]."""
    if len(impact_mass) == 0 or p.splash_mass_fraction == 0.0:
        return Batch.empty(), 0.0
    speed = np.linalg.norm(np.asarray(impact_velocity, float), axis=1)
    water = splash_mass(p, speed, np.asarray(impact_mass, float))
    batches = []
    for kind, share, nominal in (
        (SPLASH, 1.0 - p.mist_mass_fraction, p.splash_droplet_mass),
        (MIST, p.mist_mass_fraction, p.mist_droplet_mass),
    ):
        counts = _counts(rng, water * share, nominal)
        m = int(counts.sum())
        if m == 0:
            continue
        pos, vel = _launch(p, rng, np.asarray(impact_position, float), speed, counts)
        if kind == MIST and p.mist_release_time > 0.0:
            t, g = p.mist_release_time, np.array([0.0, 0.0, -p.gravity])
            floor = np.repeat(np.asarray(impact_position, float)[:, 2], counts)
            pos += vel * t + 0.5 * g * t * t
            pos[:, 2] = np.maximum(pos[:, 2], floor + 0.01)
            vel += g * t
        if kind == SPLASH:
            diam = gamma(rng, m, p.splash_diameter_mean, p.splash_diameter_shape, p.diameter_min, p.diameter_max)
        else:
            diam = log_normal(rng, m, p.mist_diameter, p.mist_diameter_sigma, p.diameter_min, p.diameter_max)
        batches.append(Batch(pos, vel, diam, np.full(m, nominal), np.full(m, kind, np.int8)))
    return Batch.concat(batches), float(water.sum())


MAX_SOURCE_ID = 2**30  # the isolated parcels' ids index a bitmap of those that have shed (1 byte per id)


def flag_room(shed, ids, name):
    """``shed`` (uint8 flags by id), grown by doubling if needed to hold every id of ``ids``; ids must lie
    in [0, MAX_SOURCE_ID)."""
    if ids.size == 0:
        return shed
    low, high = int(ids.min()), int(ids.max())
    if low < 0 or high >= MAX_SOURCE_ID:
        raise SimulationError(
            f"{name}: isolated_id holds {low if low < 0 else high}; the ids of isolated parcels must lie "
            f"in [0, {MAX_SOURCE_ID}) (the spray flags the parcels that have shed by id)"
        )
    if high < shed.size:
        return shed
    grown = np.zeros(max(2 * shed.size, high + 1, 1024), np.uint8)
    grown[: shed.size] = shed
    return grown


def new_sources(ids, shed):
    """The isolated parcels that shed now: ids whose flag in ``shed`` (uint8, indexed by id) is 0, each
    once, in id order (so independent of the stream's ordering). Returns (new ids, the index of each
    one's first row in ``ids``); the caller sets their flags. A flag per id instead of a search in the
    sorted ids that have shed: at paper scale 120k isolated ids against 180k spent took 7.6 ms a window
    (two sorts and a search), the gather of their flags 0.3 ms."""
    rows = np.flatnonzero(shed[ids] == 0)  # only the few new ones are sorted
    fresh = ids[rows]
    order = np.argsort(fresh, kind="stable")
    fresh, rows = fresh[order], rows[order]
    first_of_id = np.ones(fresh.size, bool)
    first_of_id[1:] = fresh[1:] != fresh[:-1]
    return fresh[first_of_id], rows[first_of_id]
