"""Tether segment loads: weight less buoyancy, cable drag and dead loads (paper Eq. 23).

The chain's geometry and masses are built by :mod:`tether_sim.physics.system`, the joints
between segments are :mod:`tether_sim.physics.bushing` and the ground under them
:mod:`tether_sim.physics.ground`. This module holds the force laws that act on each rigid
segment at its centre; :func:`tether_sim.physics.kernels.forces` applies them to every
segment and :func:`tether_sim.physics.kernels.potential_energy` sums their potential.

A segment is a cylinder of diameter ``D`` and length ``L`` whose body +z axis runs along
it from the lower to the upper end. Forces are in the world frame (z up) [N].

:class:`CableMaterial` is the cable as a material line (diameter and mass per material
coordinate), which a winch (:mod:`tether_sim.physics.winch`) reels in and out.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .rotations import dot, norm, scale, sub


@njit(cache=True, inline='always')
def net_weight(mass, diameter, length, air_density, gravity):
    """Weight of a segment less the buoyancy of the air it displaces [N], positive down.

    .. math:: W = (m - \\rho_{air} \\tfrac{\\pi}{4} D^2 L) g

    Parameters
    ----------
    mass : float
        Segment mass [kg].
    diameter, length : float
        Segment diameter ``D`` and length ``L`` [m].
    air_density : float
        [kg/m^3].
    gravity : float
        [m/s^2].
    """
    vol = 0.25 * math.pi * diameter * diameter * length
    return (mass - air_density * vol) * gravity


@njit(cache=True, inline='always')
def cross_flow_drag(diameter, length, air_density, cd_normal, cf_tangential, axis, vrel):
    """Cable drag on one segment by the cross-flow principle [N], world frame (Eq. 23).

    .. math:: F = \\tfrac{1}{2} \\rho C_{DT} D L |v_n| v_n
              + \\tfrac{1}{2} \\rho C_f \\pi D L |v_a| v_a \\hat t

    where ``v_a = v . t`` and ``v_n = v - v_a t`` split the air velocity relative to the
    segment into its parts along and across the axis ``t``. The paper's Eq. 23,
    ``1/2 C_DT rho v^2 S_T`` with ``S_T = D L``, applies the first term along X only
    (docs/MODEL.md, Components: Tether); the skin-friction term is ours (default 0).

    Parameters
    ----------
    diameter, length : float
        Segment diameter ``D`` and length ``L`` [m].
    air_density : float
        [kg/m^3].
    cd_normal : float
        Cross-flow drag coefficient ``C_DT`` on the projected area ``D L``.
    cf_tangential : float
        Skin-friction coefficient ``C_f`` on the wetted area ``pi D L``.
    axis : tuple (3,)
        Unit segment axis ``t`` (body +z) in the world frame.
    vrel : tuple (3,)
        Wind minus segment velocity [m/s], world frame.
    """
    va = dot(vrel, axis)
    vn = sub(vrel, scale(axis, va))
    cn = 0.5 * air_density * cd_normal * diameter * length * norm(vn)
    ct = 0.5 * air_density * cf_tangential * math.pi * diameter * length * abs(va)
    return (
        cn * vn[0] + ct * va * axis[0],
        cn * vn[1] + ct * va * axis[1],
        cn * vn[2] + ct * va * axis[2],
    )


@njit(cache=True, inline='always')
def segment_force(
    mass,
    diameter,
    length,
    air_density,
    gravity,
    cd_normal,
    cf_tangential,
    dead_load,
    axis,
    vrel,
):
    """All loads on one segment but its joints and the ground [N], world frame.

    Weight less buoyancy (:func:`net_weight`), the distributed dead load times the segment
    length, and cable drag (:func:`cross_flow_drag`), all at the segment's centre.

    Parameters
    ----------
    mass, diameter, length, air_density, gravity, cd_normal, cf_tangential : float
        As in :func:`net_weight` and :func:`cross_flow_drag`.
    dead_load : tuple (3,)
        Distributed dead load [N/m], world frame (the cantilever test of Sec. 4.1).
    axis, vrel : tuple (3,)
        As in :func:`cross_flow_drag`.
    """
    w = net_weight(mass, diameter, length, air_density, gravity)
    fd = cross_flow_drag(diameter, length, air_density, cd_normal, cf_tangential, axis, vrel)
    return (
        dead_load[0] * length + fd[0],
        dead_load[1] * length + fd[1],
        dead_load[2] * length - w + fd[2],
    )


@njit(cache=True, inline='always')
def segment_potential(mass, diameter, length, air_density, gravity, dead_load, centre):
    """Potential [J] of the weight less buoyancy and of the dead load on one segment.

    Parameters
    ----------
    mass, diameter, length, air_density, gravity : float
        As in :func:`net_weight`.
    dead_load : tuple (3,)
        Distributed dead load [N/m], world frame.
    centre : tuple (3,)
        Segment centre [m], world frame (z is the height above the ground).
    """
    w = net_weight(mass, diameter, length, air_density, gravity)
    return w * centre[2] - dot(dead_load, centre) * length


class CableMaterial:
    """The tapered cable as a material line, ``sigma`` [m] from the confluence point.

    Parameters
    ----------
    d_top, d_bottom : float
        Diameters [m] at ``sigma = 0`` and ``sigma = length`` (linear between, held at the
        end values outside).
    length : float
        The scenario's tether length [m] over which the taper runs.
    density : float
        Material density [kg/m^3].
    """

    def __init__(self, d_top: float, d_bottom: float, length: float, density: float) -> None:
        self.d_top = float(d_top)
        self.d_bottom = float(d_bottom)
        self.length = float(length)
        self.density = float(density)

    def diameter(self, sigma: np.ndarray | float) -> np.ndarray:
        s = np.clip(np.asarray(sigma, dtype=float), 0.0, self.length)
        return self.d_top + (self.d_bottom - self.d_top) * s / self.length

    def _cumulative(self, sigma: np.ndarray | float) -> np.ndarray:
        """Mass [kg] of the material between 0 and ``sigma`` (exact for the linear taper)."""
        s = np.asarray(sigma, dtype=float)
        c = self.density * math.pi / 4.0
        a, L = self.d_top, self.length
        k = (self.d_bottom - self.d_top) / L
        sc = np.clip(s, 0.0, L)
        # integral of (a + k x)^2 from 0 to sc, then the held bottom diameter beyond L
        inner = a * a * sc + a * k * sc * sc + k * k * sc**3 / 3.0
        beyond = np.maximum(s - L, 0.0) * self.d_bottom**2
        return c * (inner + beyond)

    def mass_between(self, s0: np.ndarray | float, s1: np.ndarray | float) -> np.ndarray:
        """Mass [kg] of the material between ``s0`` and ``s1``."""
        return self._cumulative(s1) - self._cumulative(s0)

    def line_density(self, sigma: float) -> float:
        """Mass per length [kg/m] at ``sigma``."""
        return float(self.density * math.pi / 4.0 * self.diameter(sigma) ** 2)
