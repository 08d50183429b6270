"""The input-trajectory file format: AMB and TDB commands to replay.

A trajectory is a :class:`relev.model.timeseries.TimeSeries` (CSV, MAT or NPZ) with

============================== ====== =====================================
channel                        unit   meaning
============================== ====== =====================================
``time_s``                     s      strictly increasing time base
``amb_<axis>_current_A``       A      additive current command on that AMB
                                      axis (``<axis>`` is e.g. ``A+45``);
                                      or ``amb_<axis>_force_N`` (N), turned
                                      into current with ``ki`` at the centre
``tdb_<axis>_demand_m``        m      piston demand of that TDB axis
                                      (``<axis>`` is e.g. ``B-45``)
============================== ====== =====================================

Every AMB axis and every TDB axis of the rig must be present (zeros where a
channel is unused); other channels (for instance an OCP's predicted states)
are carried along and ignored. Metadata keys: ``format`` (``relev-inputs/1``),
``rig_hash``, ``case``, ``solver_status``, ``relev_version`` and
``time_origin_s``, the simulation time at which the file's ``t = 0`` is
applied (a finite number). A file whose ``rig_hash`` names another rig is
refused unless the reader allows it (``allow_other_rig``): its limits and
channels may match while its inputs were computed for other dynamics.
Inputs are zero outside the time base and linearly interpolated inside it.
Currents must stay within the bias current, forces within the axis
capacity, and each TDB's radial demand within the piston stroke.

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> from relev.model.rig import load_rig
>>> rig = load_rig()
>>> t = np.linspace(0.0, 0.1, 11)
>>> tr = InputTrajectory(t, np.zeros((11, 4)), np.zeros((11, 4)), {"case": "demo"})
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> _ = tr.write(d / "inputs", rig)
>>> InputTrajectory.read(d / "inputs.npz", rig).amb_current_a.shape
(11, 4)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from relev.model.amb import linearisation
from relev.model.output import package_version
from relev.model.rig import Rig
from relev.model.simulation.inputs import TimeTable
from relev.model.timeseries import INPUTS_FORMAT, TimeSeries, TimeSeriesError

FORMAT = INPUTS_FORMAT


class TrajectoryError(ValueError):
    """A trajectory file that is refused; the message names the file and the channel."""


def amb_axes(rig: Rig) -> list[str]:
    return [f"{s.name}{a:+g}" for s in rig.amb.stations for a in rig.amb.axis_angles_from_vertical_deg]


def tdb_axes(rig: Rig) -> list[str]:
    return [f"{s.name}{a:+g}" for s in rig.tdb.stations for a in rig.amb.axis_angles_from_vertical_deg]


@dataclass
class InputTrajectory:
    """AMB additive currents ``(n, n_amb_axes)`` and TDB piston demands
    ``(n, n_tdb_axes)`` on a time base; ``extra`` holds other channels.

    Attributes
    ----------
    times_s : ndarray, (n,)
        Strictly increasing time base (s) after ``metadata["time_origin_s"]``.
    amb_current_a : ndarray, (n, n_amb_axes)
        Additive current command (A) per AMB axis, in the order of :func:`amb_axes`.
    tdb_demand_m : ndarray, (n, n_tdb_axes)
        Piston demand (m) per TDB axis, in the order of :func:`tdb_axes`.
    metadata : dict
        The file's metadata (module docstring): ``time_origin_s`` (s), the
        simulation time of ``t = 0``, ``case``, ``solver_status``, ...
    extra : dict
        Other channels: name -> (samples, unit).
    """

    times_s: np.ndarray
    amb_current_a: np.ndarray
    tdb_demand_m: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, tuple[np.ndarray, str]] = field(default_factory=dict)
    source: str = ""
    """The file it was read from (empty if built in memory)."""

    def to_table(self) -> TimeTable:
        """The simulator's input source (currents in A, demands in m), its
        times shifted by ``metadata["time_origin_s"]`` (s) to simulation time."""
        return TimeTable(
            np.asarray(self.times_s, dtype=float),
            np.asarray(self.amb_current_a, dtype=float),
            np.asarray(self.tdb_demand_m, dtype=float),
            float(self.metadata.get("time_origin_s", 0.0)),
        )

    def timeseries(self, rig: Rig) -> TimeSeries:
        ch = {"time_s": self.times_s}
        un = {"time_s": "s"}
        for k, a in enumerate(amb_axes(rig)):
            ch[f"amb_{a}_current_A"] = self.amb_current_a[:, k]
            un[f"amb_{a}_current_A"] = "A"
        for k, a in enumerate(tdb_axes(rig)):
            ch[f"tdb_{a}_demand_m"] = self.tdb_demand_m[:, k]
            un[f"tdb_{a}_demand_m"] = "m"
        for name, (data, unit) in self.extra.items():
            ch[name] = data
            un[name] = unit
        meta = {"format": FORMAT, "rig_hash": rig.hash, "relev_version": package_version(), "time_origin_s": 0.0}
        meta.update(self.metadata)
        return TimeSeries(ch, un, meta)

    def write(self, path_stem: str | Path, rig: Rig, formats: tuple[str, ...] = ("csv", "mat", "npz")) -> list[Path]:
        """Check the trajectory against ``rig``'s limits and write it.

        Parameters
        ----------
        path_stem
            The file name without its suffix.
        rig
            Its channel names, limits (bias current in A, stroke in m) and
            hash, which the files record.
        formats
            Any of ``csv``, ``mat`` (MATLAB 5) and ``npz``; the same channels,
            units (``s``, ``A``, ``m``) and metadata in each.

        Returns
        -------
        list of Path
            The files written, one per format.

        Raises
        ------
        TrajectoryError
            An input beyond the rig's limits.
        """
        validate(self, rig, str(path_stem))
        return self.timeseries(rig).write(path_stem, formats)

    @classmethod
    def read(cls, path: str | Path, rig: Rig, allow_other_rig: bool = False) -> InputTrajectory:
        """Read and check a trajectory file against the rig's channels and limits,
        and against its hash unless ``allow_other_rig``.

        Parameters
        ----------
        path
            A CSV, MAT or NPZ file with the channels of the module docstring
            (``time_s`` in s, currents in A or forces in N, demands in m).
        rig
            The rig the inputs are for.
        allow_other_rig
            Accept a file whose ``rig_hash`` names another rig.

        Returns
        -------
        InputTrajectory
            Currents in A (forces converted with the AMB's ``ki``, A/N),
            demands in m; ``source`` is ``path``.

        Raises
        ------
        TrajectoryError
            A missing channel, a wrong unit, another rig's file, or an input
            beyond the bias current, the axis capacity or the piston stroke;
            the message names the file and the channel.
        """
        p = str(path)
        try:
            ts = TimeSeries.read(path)
        except TimeSeriesError as exc:
            raise TrajectoryError(str(exc)) from None
        check_metadata(ts.metadata, rig, p, allow_other_rig)
        ch, un = ts.channels, ts.units

        def need(name: str, unit: str) -> np.ndarray:
            if name not in ch:
                raise TrajectoryError(f"{p}: missing channel {name!r}")
            if un.get(name, "") != unit:
                raise TrajectoryError(f"{p}: channel {name!r} has unit {un.get(name, '')!r}, expected {unit!r}")
            return np.asarray(ch[name], dtype=float)

        t = need("time_s", "s")
        ki, _ = linearisation(rig.amb)
        amb = []
        for a in amb_axes(rig):
            cur, frc = f"amb_{a}_current_A", f"amb_{a}_force_N"
            if cur in ch and frc in ch:
                raise TrajectoryError(f"{p}: both {cur!r} and {frc!r} given; use one")
            if frc in ch:
                f = need(frc, "N")
                if np.any(np.abs(f) > rig.amb.capacity_per_axis_n * (1 + 1e-9)):
                    raise TrajectoryError(f"{p}: channel {frc!r} exceeds the AMB axis capacity {rig.amb.capacity_per_axis_n:g} N")
                amb.append(f / ki)
            else:
                amb.append(need(cur, "A"))
        tdb = [need(f"tdb_{a}_demand_m", "m") for a in tdb_axes(rig)]
        used = {"time_s"} | {f"amb_{a}_current_A" for a in amb_axes(rig)} | {f"amb_{a}_force_N" for a in amb_axes(rig)}
        used |= {f"tdb_{a}_demand_m" for a in tdb_axes(rig)}
        extra = {k: (np.asarray(v), un.get(k, "")) for k, v in ch.items() if k not in used}
        tr = cls(t, np.column_stack(amb), np.column_stack(tdb), dict(ts.metadata), extra, p)
        validate(tr, rig, p)
        return tr


def check_metadata(meta: dict[str, Any], rig: Rig, where: str, allow_other_rig: bool = False) -> None:
    """Refuse a trajectory's metadata of another rig (``rig_hash``) unless
    ``allow_other_rig``; its ``format`` is checked as the series is read
    (:func:`relev.model.timeseries.check_series`)."""
    other = meta.get("rig_hash")
    if other is not None and str(other) != rig.hash and not allow_other_rig:
        raise TrajectoryError(
            f"{where}: metadata 'rig_hash' is {other!r}, written for another rig than {rig.name!r} ({rig.hash}); "
            "--allow-other-rig replays it anyway"
        )


def check_span(tr: InputTrajectory, start_s: float, end_s: float, where: str | None = None) -> None:
    """Refuse a trajectory that acts nowhere in a run from ``start_s`` to
    ``end_s`` (simulation time): inputs are zero outside their time base, so
    such a file would replay as no inputs at all."""
    name = where or tr.source or "the trajectory"
    origin = float(tr.metadata.get("time_origin_s", 0.0))
    first, last = origin + float(tr.times_s[0]), origin + float(tr.times_s[-1])
    if last <= start_s:
        raise TrajectoryError(
            f"{name}: metadata 'time_origin_s' = {origin:g} s puts its inputs at {first:g}-{last:g} s, "
            f"before the run starts at {start_s:g} s"
        )
    if first >= end_s:
        raise TrajectoryError(
            f"{name}: metadata 'time_origin_s' = {origin:g} s puts its inputs at {first:g}-{last:g} s, "
            f"after the run ends at {end_s:g} s"
        )


def validate(tr: InputTrajectory, rig: Rig, where: str) -> None:
    """Refuse a trajectory with a bad time base or values outside actuator limits."""
    t = np.asarray(tr.times_s, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise TrajectoryError(f"{where}: channel 'time_s' needs at least two samples")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise TrajectoryError(f"{where}: channel 'time_s' is not strictly increasing")
    na, nt = len(amb_axes(rig)), len(tdb_axes(rig))
    if tr.amb_current_a.shape != (len(t), na) or tr.tdb_demand_m.shape != (len(t), nt):
        raise TrajectoryError(f"{where}: expected {na} AMB and {nt} TDB channels of {len(t)} samples")
    for name, arr in (("AMB current", tr.amb_current_a), ("TDB demand", tr.tdb_demand_m)):
        if not np.all(np.isfinite(arr)):
            raise TrajectoryError(f"{where}: {name} channels contain NaN or infinite values")
    i0 = rig.amb.bias_current_a
    for k, a in enumerate(amb_axes(rig)):
        peak = float(np.max(np.abs(tr.amb_current_a[:, k])))
        if peak > i0 * (1 + 1e-9):
            raise TrajectoryError(f"{where}: channel 'amb_{a}_current_A' reaches {peak:.3g} A, beyond the bias current {i0:g} A")
    stroke = rig.tdb.stroke_radial_m
    for j, st in enumerate(rig.tdb.stations):
        r = np.hypot(tr.tdb_demand_m[:, 2 * j], tr.tdb_demand_m[:, 2 * j + 1])
        if float(r.max()) > stroke * (1 + 1e-6):
            raise TrajectoryError(
                f"{where}: TDB-{st.name} radial demand reaches {r.max() * 1e3:.4g} mm, beyond the "
                f"{stroke * 1e3:g} mm stroke (channels 'tdb_{st.name}*_demand_m')"
            )
