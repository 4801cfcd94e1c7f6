"""The aerial manipulator's rigid-body model, from Python.

Thin numpy wrappers over the Rust core (``uam_gym._core``) that expose the terms of the
equations of motion (docs/model.md §3)::

    M(xi) xi_ddot + C(xi, xi_dot) xi_dot + G(xi) = f

in the generalised coordinates ``xi = [x, y, z, phi, theta, psi, q1, q2]`` (world position
of the base origin, z up; ZYX Euler angles with ``R = Rz(psi) Ry(theta) Rx(phi)``; the two
arm joints, both about the body y axis). ``f`` is the total generalised force in these
coordinates (its components 4-6 are Euler-coordinate torques, not body torques).

Every function takes an optional ``params`` mapping of body parameters (docs/model.md §2):

========  ==========================================================  =================
key       meaning                                                     paper value
========  ==========================================================  =================
``m_u``   base mass, kg                                               1.5
``i_b``   base principal inertia ``[Ixx, Iyy, Izz]`` in body axes     [0.01, 0.02, 0.03]
``m_1``   link 1 mass, kg (uniform thin rod)                          0.35
``m_2``   link 2 mass, kg (uniform thin rod)                          0.35
``l_1``   link 1 length, m                                            0.2
``l_2``   link 2 length, m                                            0.2
``r_0``   arm attachment point in body axes, m                        [0, 0, -0.05]
``g``     gravitational acceleration, m/s^2 (along -z)                9.8
``m_tip`` point mass at the tip of link 2 (a payload), kg               0
========  ==========================================================  =================

Missing keys take the paper's values (:data:`PAPER_PARAMS`); ``params=None`` is the paper's
bodies. An unknown key or an invalid value (e.g. a non-positive mass) raises ``ValueError``.

Inputs are real arrays (or sequences) of shape ``(8,)`` with finite entries; anything else
raises ``ValueError`` naming the argument. Outputs are new float64 numpy arrays.

Example::

    >>> import numpy as np
    >>> from uam_gym import plant
    >>> xi, xi_dot = np.zeros(8), np.zeros(8)
    >>> round(float(plant.gravity(xi)[2]), 6)  # total weight, N
    21.56
    >>> round(float(plant.mass_matrix(xi, {"m_u": 2.0})[0, 0]), 6)  # total mass, kg
    2.7
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from uam_gym import _core

__all__ = [
    "PAPER_PARAMS",
    "coriolis",
    "energy",
    "forward_dynamics",
    "gravity",
    "mass_matrix",
]

#: The paper's bodies (docs/model.md §2), which are also the core's defaults for missing keys
#: (``tests/test_mujoco.py`` checks that the two agree).
PAPER_PARAMS: dict[str, Any] = {
    "m_u": 1.5,
    "i_b": [0.01, 0.02, 0.03],
    "m_1": 0.35,
    "m_2": 0.35,
    "l_1": 0.2,
    "l_2": 0.2,
    "r_0": [0.0, 0.0, -0.05],
    "g": 9.8,
}

ArrayLike = npt.ArrayLike


def _params(params: Mapping[str, Any] | None) -> Any:
    """``params`` as the core takes it (a dict or None); the core fills in the paper's values
    for missing keys and validates every key and value (a ``ValueError`` naming it)."""
    if params is None or isinstance(params, dict):
        return params
    if isinstance(params, Mapping):
        return dict(params)
    return params  # the core names the type it got


def mass_matrix(xi: ArrayLike, params: Mapping[str, Any] | None = None) -> np.ndarray:
    """Mass matrix ``M(xi) = d2T/dxi_dot2``, shape ``(8, 8)``, symmetric positive definite.

    Args:
        xi: generalised coordinates ``[x, y, z, phi, theta, psi, q1, q2]`` (m, rad).
        params: body parameters (see the module docs); ``None`` for the paper's.
    """
    return np.asarray(_core.mass_matrix(xi, _params(params)))


def coriolis(
    xi: ArrayLike, xi_dot: ArrayLike, params: Mapping[str, Any] | None = None
) -> np.ndarray:
    """Coriolis/centrifugal vector ``h = C(xi, xi_dot) xi_dot = M_dot xi_dot - dT/dxi``,
    shape ``(8,)``. Quadratic in ``xi_dot``; zero at ``xi_dot = 0``.

    Args:
        xi: generalised coordinates (m, rad).
        xi_dot: their rates (m/s, rad/s).
        params: body parameters; ``None`` for the paper's.
    """
    return np.asarray(_core.coriolis(xi, xi_dot, _params(params)))


def gravity(xi: ArrayLike, params: Mapping[str, Any] | None = None) -> np.ndarray:
    """Gravity vector ``G(xi) = dV/dxi``, shape ``(8,)``, with ``V = g sum_i m_i z_ci``.

    Args:
        xi: generalised coordinates (m, rad).
        params: body parameters; ``None`` for the paper's.
    """
    return np.asarray(_core.gravity(xi, _params(params)))


def energy(xi: ArrayLike, xi_dot: ArrayLike, params: Mapping[str, Any] | None = None) -> float:
    """Total mechanical energy ``T + V`` in J (potential zero at ``z = 0``, body CoMs included).

    Args:
        xi: generalised coordinates (m, rad).
        xi_dot: their rates (m/s, rad/s).
        params: body parameters; ``None`` for the paper's.
    """
    return float(_core.energy(xi, xi_dot, _params(params)))


def forward_dynamics(
    xi: ArrayLike,
    xi_dot: ArrayLike,
    f: ArrayLike,
    params: Mapping[str, Any] | None = None,
) -> np.ndarray:
    """Accelerations ``xi_ddot = M^-1 (f - C xi_dot - G)``, shape ``(8,)``.

    Args:
        xi: generalised coordinates (m, rad).
        xi_dot: their rates (m/s, rad/s).
        f: total generalised force in these coordinates (N for 1-3, N m for 4-8; 4-6 are
            Euler-coordinate torques).
        params: body parameters; ``None`` for the paper's.
    """
    return np.asarray(
        _core.forward_dynamics(
            xi,
            xi_dot,
            f,
            _params(params),
        )
    )
