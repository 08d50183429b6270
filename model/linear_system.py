"""Linear rotor–bearing systems in first-order form, ``x' = (A0 + Omega A1) x + B u``.

Two bearing models are offered, as the paper and the analyses need:

* :func:`equivalent_bearing_system`: the AMBs replaced by the rig's linearised
  equivalent stiffness and damping (``k_me``, ``c_me``), as in the paper's
  Figure 2;
* :func:`controlled_system`: the AMBs with their linearised force law
  (``ki``, ``kx``), the designed controller and the actuator lag on every
  control axis.

Both expose the same object, so Campbell, Bode and sensitivity analyses work
on either.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> rig = load_rig()
>>> sys = controlled_system(build_rotor(rig), rig)
>>> sys.n_states == 2 * sys.n_dof + 6 * 4
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from relev.model.amb import axis_vectors, linearisation
from relev.model.controller import actuator_rate_rad_s, bearing_impedance, controller_ss
from relev.model.rig import Rig
from relev.model.rotor import Rotor


@dataclass(frozen=True)
class LinearSystem:
    """First-order linear model of the rotor with its bearings.

    Attributes
    ----------
    A0, A1 : ndarray
        State matrix at zero speed and its derivative with speed.
    B_force : ndarray
        Input map of a force vector on the rotor coordinates (``n_dof`` columns).
    B_current : ndarray
        Input map of additive current commands per AMB axis (empty for the
        equivalent-bearing model).
    axis_sensors : ndarray
        ``(n_axes, n_states)`` map to the displacement along each AMB axis.
    n_dof : int
        Number of rotor coordinates; the first ``n_dof`` states are ``q``.
    expansion : ndarray
        Map from the rotor coordinates to the full FE coordinates.
    """

    A0: np.ndarray
    A1: np.ndarray
    B_force: np.ndarray
    B_current: np.ndarray
    axis_sensors: np.ndarray
    n_dof: int
    kind: str
    expansion: np.ndarray

    @property
    def n_states(self) -> int:
        return self.A0.shape[0]

    def A(self, speed_rad_s: float) -> np.ndarray:
        return self.A0 + speed_rad_s * self.A1

    def eigen(self, speed_rad_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Eigenvalues and right eigenvectors at a speed."""
        return np.linalg.eig(self.A(speed_rad_s))

    def truncated(self, cutoff_rad_s: float) -> LinearSystem:
        """The system on the rotor's modes below ``cutoff_rad_s`` (rad/s).

        See :func:`modal_truncation`; every other state is kept.
        """
        t, left, k = modal_truncation(self.A0, self.n_dof, cutoff_rad_s)
        return LinearSystem(
            left @ self.A0 @ t,
            left @ self.A1 @ t,
            left @ self.B_force,
            left @ self.B_current,
            self.axis_sensors @ t,
            k,
            self.kind,
            self.expansion @ t[: self.n_dof, :k],
        )

    def displacement_response(self, speed_rad_s: float, w_rad_s: float, force: np.ndarray) -> np.ndarray:
        """Complex steady response of the rotor coordinates to ``force e^{jwt}``."""
        a = self.A(speed_rad_s)
        x = np.linalg.solve(1j * w_rad_s * np.eye(self.n_states) - a, self.B_force @ force)
        return x[: self.n_dof]


def _real_span(vectors: np.ndarray) -> np.ndarray:
    """Orthonormal real basis of the span of eigenvectors of real eigenvalues.

    A repeated eigenvalue (the x and y planes of an isotropic rotor) can come
    back with complex eigenvectors; their real and imaginary parts lie in the
    same real eigenspace.
    """
    u, _, _ = np.linalg.svd(np.hstack([vectors.real, vectors.imag]), full_matrices=False)
    return u[:, : vectors.shape[1]]


def modal_truncation(a0: np.ndarray, n_dof: int, cutoff_rad_s: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Bases that keep the rotor's modes below a frequency, every other state kept.

    The states are ``[q, q', others]``. The rotor modes are the eigenvectors
    of the stiffness block ``-A0[q', q]`` (``M^-1 K`` with whatever stiffness
    the bearings add); those with ``sqrt(|eigenvalue|)`` below
    ``cutoff_rad_s`` (rad/s) span ``q`` and ``q'`` alike. The left basis takes
    the same rows of the inverse of the whole modal basis, so the truncation
    discards the high modes instead of projecting them orthogonally.

    Returns
    -------
    t : ndarray, (n_states, 2 k + n_others)
        Right basis: full states from the truncated ones.
    left : ndarray, (2 k + n_others, n_states)
        Left basis, ``left @ t = I``.
    k : int
        Rotor modes kept; ``t[:n_dof, :k]`` maps them to the rotor coordinates.
    """
    mu, phi = np.linalg.eig(-a0[n_dof : 2 * n_dof, :n_dof])
    keep = np.abs(mu.real) < cutoff_rad_s**2
    kept = _real_span(phi[:, keep])
    whole = np.hstack([kept, _real_span(phi[:, ~keep])])
    inv = np.linalg.inv(whole)[: kept.shape[1]]
    k, n_other = kept.shape[1], a0.shape[0] - 2 * n_dof
    t = np.zeros((a0.shape[0], 2 * k + n_other))
    left = np.zeros((2 * k + n_other, a0.shape[0]))
    for block in range(2):
        t[block * n_dof : (block + 1) * n_dof, block * k : (block + 1) * k] = kept
        left[block * k : (block + 1) * k, block * n_dof : (block + 1) * n_dof] = inv
    t[2 * n_dof :, 2 * k :] = np.eye(n_other)
    left[2 * k :, 2 * n_dof :] = np.eye(n_other)
    return t, left, k


def _mechanical(rotor: Rotor, K: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First-order form of the rotor with extra bearing stiffness and damping
    already added to ``K`` and ``C``; the rotor's internal damping is added here."""
    n = rotor.n_dof
    minv = np.linalg.inv(rotor.M)
    a0 = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ K, -minv @ (C + rotor.C)]])
    a1 = np.zeros_like(a0)
    a1[n:, :n] = -minv @ rotor.circulatory()
    a1[n:, n:] = -minv @ rotor.G
    b = np.vstack([np.zeros((n, n)), minv])
    return a0, a1, b


def amb_axis_maps(rotor: Rotor, rig: Rig) -> np.ndarray:
    """``(n_axes, n_dof)`` map from rotor coordinates to displacement along each
    AMB control axis; axes are ordered station by station."""
    e = axis_vectors(rig.amb)
    return np.vstack([e @ rotor.translation_map(f"amb_{st.name}") for st in rig.amb.stations])


def equivalent_bearing_system(
    rotor: Rotor, rig: Rig, stiffness_n_m: float | None = None, damping_n_s_m: float | None = None
) -> LinearSystem:
    """Rotor on isotropic linear springs and dampers at the AMB stations."""
    k = rig.amb.equivalent_stiffness_n_m if stiffness_n_m is None else stiffness_n_m
    c = rig.amb.equivalent_damping_n_s_m if damping_n_s_m is None else damping_n_s_m
    s = amb_axis_maps(rotor, rig)
    a0, a1, b = _mechanical(rotor, rotor.K + k * s.T @ s, c * s.T @ s)
    sensors = np.hstack([s, np.zeros_like(s)])
    return LinearSystem(a0, a1, b, np.zeros((a0.shape[0], 0)), sensors, rotor.n_dof, "equivalent", rotor.expansion)


def amb_plant(rotor: Rotor, rig: Rig) -> LinearSystem:
    """Open-loop plant: current commands per AMB axis to axis displacements.

    States ``[q, q', currents]``: the rotor with the AMB negative stiffness
    ``-kx`` and the actuator lag; ``B_current`` takes the current commands.
    """
    n = rotor.n_dof
    ki, kx = linearisation(rig.amb)
    s = amb_axis_maps(rotor, rig)
    na = s.shape[0]
    wa = actuator_rate_rad_s(rig.amb)
    m0, m1, bq = _mechanical(rotor, rotor.K - kx * s.T @ s, np.zeros((n, n)))
    nx = 2 * n + na
    a0 = np.zeros((nx, nx))
    a1 = np.zeros((nx, nx))
    a0[: 2 * n, : 2 * n] = m0
    a1[: 2 * n, : 2 * n] = m1
    a0[n : 2 * n, 2 * n :] = ki * (bq[n:] @ s.T)
    a0[2 * n :, 2 * n :] = -wa * np.eye(na)
    b_cur = np.zeros((nx, na))
    b_cur[2 * n :] = wa * np.eye(na)
    b_force = np.zeros((nx, n))
    b_force[n : 2 * n] = bq[n:]
    sensors = np.zeros((na, nx))
    sensors[:, :n] = s
    return LinearSystem(a0, a1, b_force, b_cur, sensors, n, "plant", rotor.expansion)


def controlled_system(rotor: Rotor, rig: Rig) -> LinearSystem:
    """Rotor with linearised AMBs, the designed controller and actuator lag.

    States: ``[q, q', currents (1 per axis), controller states (5 per axis)]``;
    ``B_current`` adds a current command to each axis (after the controller).
    """
    plant = amb_plant(rotor, rig)
    ac, bc, cc, dc = controller_ss(rig.controller)
    na, nc, npl = plant.axis_sensors.shape[0], ac.shape[0], plant.n_states
    nx = npl + na * nc
    a0 = np.zeros((nx, nx))
    a1 = np.zeros((nx, nx))
    a0[:npl, :npl] = plant.A0
    a1[:npl, :npl] = plant.A1
    for k in range(na):
        rows = slice(npl + k * nc, npl + (k + 1) * nc)
        y = plant.axis_sensors[k]
        a0[rows, rows] = ac
        a0[rows, :npl] += bc @ y[None, :]
        # u = Cc xc + Dc y enters the plant through its current-command column
        bu = plant.B_current[:, k]
        a0[:npl, rows] += np.outer(bu, cc[0])
        a0[:npl, :npl] += dc[0, 0] * np.outer(bu, y)
    b_cur = np.zeros((nx, na))
    b_cur[:npl] = plant.B_current
    b_force = np.zeros((nx, plant.n_dof))
    b_force[:npl] = plant.B_force
    sensors = np.zeros((na, nx))
    sensors[:, :npl] = plant.axis_sensors
    return LinearSystem(a0, a1, b_force, b_cur, sensors, plant.n_dof, "controller", plant.expansion)


def frequency_response(a: np.ndarray, b: np.ndarray, c: np.ndarray, w_rad_s: np.ndarray, check_rtol: float = 1e-6) -> np.ndarray:
    """``C (jw I - A)^-1 B`` on a frequency grid, shape ``(len(w), p, m)``.

    Uses one eigendecomposition of ``A`` (cost O(n p m) per frequency) and
    checks it against direct solves at three frequencies; if the modal basis
    is too ill-conditioned it falls back to a solve per frequency.
    """
    w = np.asarray(w_rad_s, dtype=float)
    lam, vec = np.linalg.eig(a)
    cv = c @ vec
    vb = np.linalg.solve(vec, b)
    out = np.einsum("pn,wn,nm->wpm", cv, 1.0 / (1j * w[:, None] - lam[None, :]), vb)
    eye = np.eye(a.shape[0])
    probe = np.unique(np.linspace(0, len(w) - 1, 3).astype(int))
    for k in probe:
        direct = c @ np.linalg.solve(1j * w[k] * eye - a, b)
        if np.linalg.norm(out[k] - direct) > check_rtol * max(np.linalg.norm(direct), 1e-300):
            return np.array([c @ np.linalg.solve(1j * wk * eye - a, b) for wk in w])
    return out


def bearing_coefficients(rig: Rig, w_rad_s: float, bearing: str) -> complex:
    """Complex restoring force per unit displacement of one AMB axis at ``w``.

    ``bearing`` is ``"equivalent"`` (``k_me + j w c_me``, the paper's model) or
    ``"controller"`` (the designed loop with actuator, linearised force law).
    """
    if bearing == "equivalent":
        return complex(rig.amb.equivalent_stiffness_n_m, w_rad_s * rig.amb.equivalent_damping_n_s_m)
    if bearing == "controller":
        ki, kx = linearisation(rig.amb)
        return complex(bearing_impedance(rig.amb, rig.controller, np.array([w_rad_s]), ki, kx)[0])
    raise ValueError(f"bearing must be 'equivalent' or 'controller', not {bearing!r}")


def synchronous_response(
    rotor: Rotor, rig: Rig, speed_rad_s: float, force: np.ndarray, bearing: str = "equivalent"
) -> np.ndarray:
    """Steady response ``Q`` to a force ``Re(F e^{j Omega t})`` synchronous with the spin.

    Solves the dynamic stiffness of the rotor with its AMBs, each closed axis
    acting as the impedance of :func:`bearing_coefficients`; this equals the
    state-space steady state because the controller is decentralised.
    """
    w = speed_rad_s
    s = amb_axis_maps(rotor, rig)
    h = bearing_coefficients(rig, w, bearing)
    z = rotor.K + w * rotor.circulatory() + h * (s.T @ s) - w**2 * rotor.M + 1j * w * (rotor.C + w * rotor.G)
    return np.linalg.solve(z, force)


def orbit_semi_major(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Largest radius of the elliptical orbit ``(Re(U e^{jwt}), Re(V e^{jwt}))``.

    With ``w = u + j v = W_f e^{jwt} + W_b e^{-jwt}`` the semi-major axis is
    ``|W_f| + |W_b|``.
    """
    wf = (u + 1j * v) / 2
    wb = (np.conj(u) + 1j * np.conj(v)) / 2
    return np.abs(wf) + np.abs(wb)
