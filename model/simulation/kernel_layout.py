"""Layouts the simulator's compiled kernel shares with its callers: the
parameter vector, the energy accumulator, the per-TDB statistics and the
status codes (:mod:`relev.model.simulation.kernel`)."""

# layout of the parameter vector ``par``
P_KM, P_CM, P_I0, P_CT, P_MU, P_RJ, P_VREG, P_HA, P_HB = range(9)
P_KTE, P_CTE, P_STROKE, P_FBLOCK, P_WP, P_OMEGA, P_AMB_LIMIT, P_ENERGY, P_GUARD, P_STRETCH = range(9, 19)
N_PAR = 19

# energy accumulator slots; the sampled audit's checked steps and their largest relative residual
E_UNB, E_DIST, E_GRAV, E_AMB, E_PISTON, E_FRIC, E_NORMAL, E_DISS, E_CIRC, E_CHECKED, E_STEP_MAX = range(11)
N_ENERGY = 11

# energy audits (``par[P_ENERGY]``): none; every step's dissipation and circulatory work
# accumulated; the energy identity of recorded steps checked alone
AUDIT_OFF, AUDIT_FULL, AUDIT_SAMPLED = 0, 1, 2
# the sampled audit checks every recorded step where each step is taken (contact onsets,
# impacts, bouncing) and one recorded step in this many in free and rub stretches, whose
# steps repeat the same terms
SAMPLED_LONG_STEP_EVERY = 10

# per-TDB slots of ``stats``: time in contact, last and first contact time,
# peak force, peak force of the first contact episode, that episode's state
# (0 before it, 1 in it, 2 after it)
N_TDB_STATS = 6

# kinds of stretch (``par[P_STRETCH]``): every step taken; a free stretch,
# ended near contact; a rub stretch, ended where the contacts change
STRETCH_ALL, STRETCH_FREE, STRETCH_RUB = 0, 1, 2

# status codes
OK, NEWTON_FAILED, NONFINITE, AMB_GAP_EXCEEDED, NEAR_CONTACT, CONTACT_CHANGED = 0, 1, 2, 3, 4, 5
