"""The simulator's feedback interface: measurements only, sampled commands, the paper's strategies on it."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import relev.ocp as ocp_package
from relev.analysis.sampled_strategies import FollowRotor, PlanPlayback, as_sampled
from relev.analysis.strategies import paper_strategy
from relev.model.simulation.assembly import load_models
from relev.model.simulation.feedback import Command, Keyphasor, Sensors, UnmeasuredSignal
from relev.model.simulation.inputs import SimSetup, SpeedProfile, TimeTable
from relev.model.simulation.rub import bring_into_rub
from relev.model.simulation.runner import SimOptions, simulate
from relev.model.unbalance import Unbalance
from relev.ocp.case import load_case
from relev.ocp.perturbation import keyphasor_start_s

OPT = SimOptions(progress=False, energy_audit="off")


@pytest.fixture(scope="module")
def models():
    return load_models(None)


def _free_setup(rig, **kw) -> SimSetup:
    return SimSetup(0.02, SpeedProfile.constant(900.0), Unbalance.on_disks(rig, {"disk2": 2e-3}), **kw)


class Reads:
    """Reads one named signal of each measurement, commands nothing."""

    rate_hz = 20_000.0

    def __init__(self, name: str):
        self.name, self.seen = name, []

    def start(self, layout) -> None:
        pass

    def update(self, m) -> Command:
        self.seen.append(getattr(m, self.name))
        return Command()


def test_a_strategy_reading_state_that_is_not_measured_is_refused(models):
    rig, _, sm = models
    for name in ("q", "rotor_velocity", "contact_force_N", "lam"):
        with pytest.raises(UnmeasuredSignal, match=f"'{name}'.*amb_sensor_m"):
            simulate(sm, _free_setup(rig, strategies=[Reads(name)]), OPT)
    # without TDB-plane probes the follow law has nothing to follow
    follow = FollowRotor("A", 0.0)
    with pytest.raises(ValueError, match="probes"):
        simulate(sm, _free_setup(rig, strategies=[follow], sensors=Sensors(tdb_probes=False)), OPT)
    blind = Reads("tdb_probe_m")
    simulate(sm, _free_setup(rig, strategies=[blind], sensors=Sensors(tdb_probes=False)), OPT)
    assert blind.seen and all(x is None for x in blind.seen)


def test_bad_strategies_and_commands_are_refused_naming_them(models):
    rig, _, sm = models

    class Wrong(Reads):
        def update(self, m) -> Command:
            return Command(amb_current_a=np.zeros(3))

    with pytest.raises(ValueError, match=r"Wrong returned Command\.amb_current_a of shape"):
        simulate(sm, _free_setup(rig, strategies=[Wrong("t_s")]), OPT)
    slow = Reads("t_s")
    slow.rate_hz = 30_000.0  # 3.33 steps of 1e-5 s
    with pytest.raises(ValueError, match="rate_hz"):
        simulate(sm, _free_setup(rig, strategies=[slow]), OPT)
    with pytest.raises(ValueError, match="fixed step"):
        simulate(sm, _free_setup(rig, strategies=[Reads("t_s")]), OPT.with_steps(4e-5))


def test_measurements_carry_the_stated_noise_and_the_sensor_readings(models):
    rig, _, sm = models
    clean, noisy = Reads("amb_sensor_m"), Reads("amb_sensor_m")
    simulate(sm, _free_setup(rig, strategies=[clean]), OPT)
    simulate(sm, _free_setup(rig, strategies=[noisy], sensors=Sensors(displacement_noise_m=1e-6, seed=3)), OPT)
    diff = np.array(noisy.seen) - np.array(clean.seen)
    # 400 updates x 4 axes: the sample rms is within 10 % of 1 um
    assert diff.shape == (400, 4)
    assert 0.9e-6 < float(np.sqrt(np.mean(diff**2))) < 1.1e-6
    # the clean reading is the sensor's own displacement: updates every 5 steps, records every 10
    res = simulate(sm, _free_setup(rig, strategies=[Reads("t_s")]), OPT)
    ch = res.channels["amb_A+45_displacement_m"]
    read = np.array(clean.seen)[2::2, 0]
    assert np.max(np.abs(read - ch[: len(read)])) < 1e-9 * np.max(np.abs(ch))


def test_the_keyphasor_times_each_revolution():
    kp = Keyphasor()
    speed = SpeedProfile.ramp(0.0, 0.1, 800.0, 1000.0)
    t = np.arange(0, 10001) * 1e-5
    theta = speed.angle(t)
    for a, b in ((0, 3000), (3000, 3001), (3001, 10001)):
        kp.observe(t[a:b], theta[a:b])
    seen = []
    for ts in t[::7]:
        last, _ = kp.read(float(ts))
        if math.isfinite(last) and (not seen or seen[-1] != last):
            seen.append(last)
    # the true pulse instants: theta(t) = 2 pi k
    fine = np.linspace(0, 0.1, 2_000_001)
    true = np.interp(2 * np.pi * np.arange(1, len(seen) + 1), speed.angle(fine), fine)
    assert len(seen) == int(theta[-1] // (2 * np.pi))
    assert np.max(np.abs(np.array(seen) - true)) < 1e-9


def test_a_plan_played_at_the_step_rate_is_the_open_loop_replay(models):
    rig, _, sm = models
    times = np.linspace(0.0, 0.01, 41)
    amb = 0.3 * np.sin(2 * np.pi * 400 * times)[:, None] * np.array([1.0, -0.5, 0.2, 0.7])
    tdb = 20e-6 * np.cos(2 * np.pi * 250 * times)[:, None] * np.array([1.0, 0.0, 0.0, 1.0])
    table = TimeTable(times, amb, tdb, offset_s=0.004)
    kernel = simulate(sm, _free_setup(rig, inputs=[table]), OPT)

    class EndOfHold(PlanPlayback):
        def start(self, layout) -> None:
            super().start(layout)
            self.half_period_s = 1.0 / self.rate_hz  # the kernel takes each step's input at its end

    sampled = simulate(sm, _free_setup(rig, strategies=[EndOfHold(table, rate_hz=1e5)]), OPT)
    for name in ("amb_A+45_input_A", "tdb_B_piston_demand_y_m", "amb_B-45_displacement_m", "tdb_A_rotor_x_m"):
        a, b = kernel.channels[name], sampled.channels[name]
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(a)), name


def test_the_keyphasor_trigger_starts_a_plan_in_phase(models):
    rig, _, sm = models
    speed = SpeedProfile.constant(900.0)
    rev = 2 * np.pi / 900.0
    table = TimeTable(np.array([0.0, 1e-3]), np.ones((2, 4)) * 0.1)
    phase = 1.0
    play = PlanPlayback(table, trigger_phase_rad=phase, request_s=0.0123)
    simulate(sm, dataclasses.replace(_free_setup(rig, strategies=[play]), speed=speed), OPT)
    # the truth-based trigger: the first instant after the request at which theta = phase (mod 2 pi)
    expected = keyphasor_start_s(0.0123, phase / 900.0, rev)
    assert abs(play.offset_s - expected) < 1e-9


@pytest.fixture(scope="module")
def rub_m22g(models):
    rig, _, sm = models
    case = load_case(str(Path(ocp_package.__file__).parent / "cases" / "m22g.toml"), rig)
    ub = case.unbalance.unbalance(rig)
    speed = SpeedProfile.constant(case.speed_rad_s)
    into = bring_into_rub(sm, ub, speed, case.disturbance, case.settle_s, OPT)
    assert into.in_rub
    return case, ub, speed, into


@pytest.mark.slow
def test_the_paper_strategies_on_the_interface_reproduce_the_kernel_law(models, rub_m22g):
    """From the 22 g case's rub, the paper's third strategy (TDB-B, the
    rubbing one, follows at once, TDB-A 0.3 s later, synchronous AMB
    currents over 0.1-0.5 s). Sampled at 20 kHz with the keyphasor's phase,
    it keeps the outcome, the peak within the first-impact step-size
    tolerance (2.3 %, 1e-5 s against 2.5e-6 s) and the end of contact within
    a revolution; the synchronous currents follow the exact ones within the
    hold's 3 % (Omega T / 2)."""
    rig, rotor, sm = models
    case, ub, speed, into = rub_m22g
    st = into.run.final_state
    start = float(st.t_s)
    follow, inputs = paper_strategy("tdb_staggered_amb_sync", rotor, rig, ub, case.speed_rad_s, start, into.loaded_tdb)
    setup = SimSetup(0.7, speed, ub, True, follow=follow, inputs=inputs)
    kernel = simulate(sm, setup, OPT, st)
    sampled = simulate(sm, as_sampled(setup), OPT, st)
    t_end = start + 0.7
    assert kernel.contact_free_between(t_end - 0.1, t_end) and sampled.contact_free_between(t_end - 0.1, t_end)
    assert abs(sampled.peak_contact_force_N / kernel.peak_contact_force_N - 1) < 0.023
    # the last contact of either TDB (a light re-touch of TDB-B, 22 ms after its
    # release, comes in the kernel's run and not in the sampled one)
    ends = [max(v["last_contact_s"] or 0.0 for v in r.contact_stats.values()) for r in (kernel, sampled)]
    assert abs(ends[0] - ends[1]) < case.revolution_s
    t = kernel.channels["time_s"]
    on = (t > start + 0.15) & (t < start + 0.45)
    exact = kernel.channels["amb_A+45_input_A"][on]
    held = sampled.channels["amb_A+45_input_A"][on]
    assert np.sqrt(np.mean((held - exact) ** 2)) < 0.03 * np.sqrt(2 * np.mean(exact**2))
