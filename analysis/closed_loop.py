"""The linear rotor–AMB closed loop as a ``control`` system with named signals.

:func:`closed_loop` assembles, with :func:`control.interconnect`, the rotor at
one speed and its bearings from named subsystems:

* ``rotor``: the free-free rotor, forces (N) in, displacements (m) out;
* ``amb``: the linearised force law ``f = ki i + kx x`` of every control axis;
* ``actuator``: the amplifier/coil lag from current command to coil current;
* ``sensor_filter_<axis>`` and ``controller_<axis>``: per axis, the
  Butterworth sensor filter, then the lead and PID stages, split from
  :func:`relev.model.controller.controller_ss`.

With ``bearing="equivalent"`` one ``bearing`` block of springs and dampers
(``k_me``, ``c_me`` on every axis, the paper's Figure 2 model) replaces the
last four.

Signals, with ``<axis>`` a station and angle such as ``A_p45`` (AMB-A, axis at
+45 degrees from the vertical) and ``<disk>``, ``<tdb>`` the rig's names:

* inputs ``<disk>_fx``, ``<disk>_fy``: forces at the disks (N), for
  instance an unbalance;
* inputs ``current_cmd_<axis>``: current (A) added to the controller's
  command (designed loop only);
* outputs ``tdb_<tdb>_x``, ``tdb_<tdb>_y``: rotor displacement at the TDBs (m);
* outputs ``amb_<axis>``: rotor displacement along the axis at the AMB
  sensor (m);
* outputs ``current_<axis>``: coil current (A, designed loop only).

The states are ordered as in
:func:`relev.model.linear_system.controlled_system` and
:func:`relev.model.linear_system.equivalent_bearing_system` (rotor
coordinates, their rates, then the currents and per axis the controller), so
its state matrix is theirs up to rounding. The speed enters the rotor block
only, linearly: :class:`ClosedLoop` keeps the loop at zero speed and the speed
derivative of its state matrix, so a sweep over speed interconnects once.

Examples
--------
>>> from relev.model.rig import load_rig
>>> from relev.model.rotor import build_rotor
>>> rig = load_rig()
>>> cl = closed_loop(build_rotor(rig), rig, speed_rad_s=840.0)
>>> cl.input_labels[:2], cl.input_labels[-1]
(['disk1_fx', 'disk1_fy'], 'current_cmd_B_m45')
>>> cl.output_labels[:4]
['tdb_A_x', 'tdb_A_y', 'tdb_B_x', 'tdb_B_y']
>>> bool(cl.poles().real.max() < 0.0)
True
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from relev.model.amb import linearisation
from relev.model.controller import actuator_rate_rad_s, controller_ss
from relev.model.linear_system import LinearSystem, equivalent_bearing_system, modal_truncation
from relev.model.rig import Rig
from relev.model.rotor import Rotor

BEARINGS = ("controller", "equivalent")


def axis_tags(rig: Rig) -> list[str]:
    """Signal-name tag of each AMB control axis, station by station (``A_p45``)."""
    out = []
    for st in rig.amb.stations:
        for a in rig.amb.axis_angles_from_vertical_deg:
            # signal names may hold word characters only
            angle = f"{abs(a):g}".replace(".", "_")
            out.append(f"{st.name}_{'p' if a >= 0 else 'm'}{angle}")
    return out


def force_inputs(rig: Rig) -> list[str]:
    """Names of the disk-force inputs, ``fx`` and ``fy`` disk by disk."""
    return [f"{d.name}_{c}" for d in rig.disks for c in ("fx", "fy")]


def tdb_outputs(rig: Rig) -> list[str]:
    """Names of the TDB displacement outputs, ``x`` and ``y`` station by station."""
    return [f"tdb_{s.name}_{c}" for s in rig.tdb.stations for c in ("x", "y")]


def _static(d: np.ndarray, inputs: list[str], outputs: list[str], name: str) -> ct.StateSpace:
    m, p = len(inputs), len(outputs)
    return ct.ss(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p, 0)), d, inputs=inputs, outputs=outputs, name=name)


def _rotor_block(rotor: Rotor, rig: Rig, free: LinearSystem, speed_rad_s: float, tags: list[str], rates: bool) -> ct.StateSpace:
    n = rotor.n_dof
    disks = np.vstack([rotor.translation_map(d.name) for d in rig.disks])
    tdbs = np.vstack([rotor.translation_map(f"tdb_{s.name}") for s in rig.tdb.stations])
    axes = free.axis_sensors[:, :n]
    b = free.B_force @ np.vstack([disks, axes]).T
    rows = [np.hstack([tdbs, np.zeros_like(tdbs)]), np.hstack([axes, np.zeros_like(axes)])]
    outputs = tdb_outputs(rig) + [f"amb_{t}" for t in tags]
    if rates:
        rows.append(np.hstack([np.zeros_like(axes), axes]))
        outputs += [f"amb_rate_{t}" for t in tags]
    c = np.vstack(rows)
    return ct.ss(
        free.A(speed_rad_s),
        b,
        c,
        np.zeros((c.shape[0], b.shape[1])),
        inputs=force_inputs(rig) + [f"force_{t}" for t in tags],
        outputs=outputs,
        states=[f"q[{i}]" for i in range(n)] + [f"dq[{i}]" for i in range(n)],
        name="rotor",
    )


def _sensor_and_controller(rig: Rig, tag: str) -> tuple[ct.StateSpace, ct.StateSpace]:
    """The axis controller split after its sensor filter, state for state."""
    a, b, c, d = controller_ss(rig.controller)
    # states [y_f, y_f', lead, integral, derivative filter]: the filter feeds
    # the rest through y_f alone and is fed by nothing else
    ok = not (a[:2, 2:].any() or a[2:, 1].any() or b[2:].any() or c[0, 1] or d.any())
    if not ok:
        raise ValueError("controller_ss no longer starts with a sensor filter whose output is its first state")
    sensor = ct.ss(
        a[:2, :2],
        b[:2],
        [[1.0, 0.0]],
        [[0.0]],
        inputs=[f"amb_{tag}"],
        outputs=[f"filtered_{tag}"],
        states=["y_f", "y_f_rate"],
        name=f"sensor_filter_{tag}",
    )
    ctrl = ct.ss(
        a[2:, 2:],
        a[2:, :1],
        c[:, 2:],
        c[:, :1],
        inputs=[f"filtered_{tag}"],
        outputs=[f"command_{tag}"],
        states=["lead", "integral", "derivative_filter"],
        name=f"controller_{tag}",
    )
    return sensor, ctrl


def _assemble(rotor: Rotor, rig: Rig, speed_rad_s: float, bearing: str) -> tuple[ct.StateSpace, LinearSystem]:
    if bearing not in BEARINGS:
        raise ValueError(f"bearing must be one of {BEARINGS}, not {bearing!r}")
    tags = axis_tags(rig)
    na = len(tags)
    # zero bearing coefficients leave the free-free rotor
    free = equivalent_bearing_system(rotor, rig, 0.0, 0.0)
    disp = [f"amb_{t}" for t in tags]
    force = [f"force_{t}" for t in tags]
    inputs, outputs = force_inputs(rig), tdb_outputs(rig) + disp
    inplist, outlist = [f"rotor.{u}" for u in inputs], [f"rotor.{y}" for y in outputs]
    if bearing == "equivalent":
        k, c = rig.amb.equivalent_stiffness_n_m, rig.amb.equivalent_damping_n_s_m
        rates = [f"amb_rate_{t}" for t in tags]
        bear = _static(np.hstack([-k * np.eye(na), -c * np.eye(na)]), disp + rates, force, "bearing")
        syslist = [_rotor_block(rotor, rig, free, speed_rad_s, tags, rates=True), bear]
    else:
        ki, kx = linearisation(rig.amb)
        current = [f"current_{t}" for t in tags]
        command = [f"command_{t}" for t in tags]
        amb = _static(np.hstack([ki * np.eye(na), kx * np.eye(na)]), current + disp, force, "amb")
        wa, eye = actuator_rate_rad_s(rig.amb), np.eye(na)
        actuator = ct.ss(-wa * eye, wa * eye, eye, 0.0 * eye, inputs=command, outputs=current, states=tags, name="actuator")
        syslist = [_rotor_block(rotor, rig, free, speed_rad_s, tags, rates=False), actuator, amb]
        for t in tags:
            syslist += _sensor_and_controller(rig, t)
        # a commanded current adds to the controller's at the amplifier input
        inputs += [f"current_cmd_{t}" for t in tags]
        inplist += [f"actuator.{u}" for u in command]
        outputs += current
        outlist += [f"actuator.{y}" for y in current]
    loop = ct.interconnect(
        syslist, inplist=inplist, outlist=outlist, inputs=inputs, outputs=outputs, name=f"closed_loop_{bearing}"
    )
    return loop, free


def closed_loop(rotor: Rotor, rig: Rig, speed_rad_s: float = 0.0, bearing: str = "controller") -> ct.StateSpace:
    """The rotor on its AMBs at one speed, as a ``control`` system.

    Parameters
    ----------
    rotor
        Rotor model, full or reduced.
    rig
        Supplies the disks, TDB and AMB stations, the AMB data and the
        controller gains.
    speed_rad_s
        Rotor speed (rad/s); it sets the gyroscopic and internal-damping terms.
    bearing
        ``"controller"``: the designed loop (rotor, ``amb``, ``actuator``,
        ``sensor_filter_<axis>``, ``controller_<axis>``);
        ``"equivalent"``: springs and dampers ``k_me``, ``c_me`` per axis.

    Returns
    -------
    control.StateSpace
        Interconnected system (a ``control.LinearICSystem``) with the inputs
        and outputs of the module docstring: forces in N, currents in A,
        displacements in m.

    Examples
    --------
    >>> from relev.model.rig import load_rig
    >>> from relev.model.rotor import build_rotor
    >>> rig = load_rig()
    >>> eq = closed_loop(build_rotor(rig), rig, 840.0, bearing="equivalent")
    >>> eq.ninputs, eq.noutputs, eq.nstates
    (6, 8, 344)
    >>> gain = eq(1j * 840.0)[eq.find_output("tdb_A_x"), eq.find_input("disk1_fx")]
    >>> f"{abs(gain):.2e} m/N"
    '2.06e-07 m/N'
    """
    return _assemble(rotor, rig, speed_rad_s, bearing)[0]


@dataclass(frozen=True)
class ClosedLoop:
    """The closed loop over speed, ``A(Omega) = A0 + Omega A1``.

    It offers ``A``, ``n_dof``, ``expansion`` and ``kind`` as a
    :class:`relev.model.linear_system.LinearSystem` does, so the Campbell
    analysis can track its modes.

    Attributes
    ----------
    system : control.StateSpace
        The loop at zero speed, signals named.
    A1 : ndarray
        Derivative of the state matrix with speed (1/rad).
    n_dof : int
        Number of rotor coordinates; the first ``n_dof`` states are ``q``.
    expansion : ndarray
        Map from the rotor coordinates to the full FE coordinates.
    kind : str
        ``"controller"`` or ``"equivalent"``.
    """

    system: ct.StateSpace
    A1: np.ndarray
    n_dof: int
    expansion: np.ndarray
    kind: str

    @property
    def n_states(self) -> int:
        return self.system.nstates

    def A(self, speed_rad_s: float) -> np.ndarray:
        """State matrix (1/s) at the speed (rad/s)."""
        return self.system.A + speed_rad_s * self.A1

    def at(self, speed_rad_s: float, inputs: list[str] | None = None, outputs: list[str] | None = None) -> ct.StateSpace:
        """The loop at a speed (rad/s), signals and states named.

        ``inputs`` and ``outputs``, if given, keep only those signals, in that order.
        """
        s = self.system
        inp = s.input_labels if inputs is None else list(inputs)
        out = s.output_labels if outputs is None else list(outputs)
        ki = [s.input_labels.index(u) for u in inp]
        ko = [s.output_labels.index(y) for y in out]
        return ct.ss(
            self.A(speed_rad_s),
            s.B[:, ki],
            s.C[ko],
            s.D[np.ix_(ko, ki)],
            inputs=inp,
            outputs=out,
            states=s.state_labels,
            name=s.name,
        )

    def truncated(self, cutoff_rad_s: float) -> ClosedLoop:
        """The loop on the rotor's modes below ``cutoff_rad_s`` (rad/s), signals named.

        Its rotor states are modal (``eta[k]``, ``deta[k]``); every other
        state, input and output is the loop's own. See
        :func:`relev.model.linear_system.modal_truncation`.
        """
        s = self.system
        t, left, k = modal_truncation(s.A, self.n_dof, cutoff_rad_s)
        states = [f"rotor_eta[{i}]" for i in range(k)] + [f"rotor_deta[{i}]" for i in range(k)]
        small = ct.ss(
            left @ s.A @ t,
            left @ s.B,
            s.C @ t,
            s.D,
            inputs=s.input_labels,
            outputs=s.output_labels,
            states=states + s.state_labels[2 * self.n_dof :],
            name=s.name,
        )
        return ClosedLoop(small, left @ self.A1 @ t, k, self.expansion @ t[: self.n_dof, :k], self.kind)


def closed_loop_over_speed(rotor: Rotor, rig: Rig, bearing: str = "controller") -> ClosedLoop:
    """:func:`closed_loop` at zero speed with the speed derivative of its state matrix.

    Parameters
    ----------
    rotor, rig
        The FE rotor and its rig.
    bearing
        ``"controller"`` (the designed loop: linearised AMB law, actuator,
        sensor filter, controller) or ``"equivalent"`` (the paper's k_me, c_me).

    Returns
    -------
    ClosedLoop
        ``loop.at(speed_rad_s)`` is the loop at a speed as a ``control.StateSpace``
        with named signals: forces on the disks (N) and current commands (A)
        in, displacements at the TDBs and AMB sensors (m) out.

    Examples
    --------
    >>> from relev.model.rig import load_rig
    >>> from relev.model.rotor import build_rotor
    >>> rig = load_rig()
    >>> rotor = build_rotor(rig)
    >>> loop = closed_loop_over_speed(rotor, rig)
    >>> direct = closed_loop(rotor, rig, 1500.0)
    >>> bool(abs(loop.A(1500.0) - direct.A).max() <= 1e-12 * abs(direct.A).max())
    True
    """
    loop, free = _assemble(rotor, rig, 0.0, bearing)
    nr = free.n_states
    # interconnect stacks the subsystems' states in list order, rotor first
    if not all(lbl.startswith("rotor_") for lbl in loop.state_labels[:nr]):
        raise ValueError("the rotor's states are not the first of the interconnection")
    a1 = np.zeros_like(loop.A)
    a1[:nr, :nr] = free.A1
    return ClosedLoop(loop, a1, rotor.n_dof, free.expansion, bearing)
