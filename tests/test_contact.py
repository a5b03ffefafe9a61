"""The DEM contact law against rigid-body impact theory and Hertz-Mindlin contact mechanics.

Rigid-body Coulomb impact of a sphere (I = 2/5 m R^2) on a wall, or of two equal spheres, with
normal approach speed v_n and tangential slip u_0 (no spin), restitution e and friction mu:
  - sticking (u_0 / v_n < 7/2 mu (1 + e)): it leaves rolling, v_t = R omega = 5/7 u_0;
  - sliding (above): the tangential impulse is mu (1 + e) m v_n, so Delta v_t = mu (1 + e) v_n
    (relative velocities for a pair), and the spin is R omega = 5/2 Delta v_t.
The soft, damped Hertz contact differs in one known way: at these low e the damped normal force
turns attractive just before separation, so a sliding contact (|F_t| = mu |F_n|) collects
mu integral |F_n| dt, more than mu (1 + e) m v_n. `limit_damping` removes the pull (and raises the
effective restitution): then the Coulomb impulse is exact, which shows that the pull, not the
tangential law, is the whole difference (docs/dem.md, "The contact law").
"""

import math

import pytest

from bedarmor.dem import contact
from bedarmor.dem.settings import dem_config

ROLLING = 5 / 7
V_WALL, V_PAIR = 0.1, 0.001  # m/s; a pair at low speed keeps its line of centres fixed during contact


ENGINES = ["granular", "lean"]  # LAMMPS's pair granular + fix wall/gran, and bedarmor's plugin style
engines = pytest.mark.parametrize("engine", ENGINES)


def config_at(restitution, engine="granular", law="mindlin/force"):
    values = {"restitution": restitution, "contact_engine": engine, "tangential_law": law}
    return dem_config(values, preset_name="tiny")


@pytest.mark.parametrize("restitution", [0.01, 0.06])
@pytest.mark.parametrize("wall", [True, False], ids=["wall", "pair"])
@engines
def test_oblique_impact_below_the_sliding_threshold_leaves_rolling(restitution, wall, engine):
    v_n = V_WALL if wall else V_PAIR
    out = contact.impact(config_at(restitution, engine), v_n, v_n, wall=wall)
    assert out.tangential / v_n == pytest.approx(ROLLING, abs=0.01)
    assert out.spin / v_n == pytest.approx(ROLLING, abs=0.01)


def test_plain_mindlin_fails_the_rolling_test():
    """The law bedarmor used before: while sliding it stores the damping force and spins too little."""
    config = config_at(0.01)
    out = contact.impact(config, V_WALL, V_WALL, model=contact.contact_model(config, tangential="mindlin"))
    assert abs(out.spin / V_WALL - ROLLING) > 0.3


@pytest.mark.parametrize("restitution", [0.01, 0.06])
@pytest.mark.parametrize("wall", [True, False], ids=["wall", "pair"])
@engines
def test_sliding_impact_takes_the_coulomb_impulse_plus_the_attractive_tail(restitution, wall, engine):
    config = config_at(restitution, engine)
    v_n = V_WALL if wall else V_PAIR
    u_0 = 4 * v_n  # 4 > 7/2 mu (1 + e) = 1.77-1.86: sliding throughout
    out = contact.impact(config, v_n, u_0, wall=wall)
    loss = u_0 - out.tangential
    coulomb = config.friction * (1 + restitution) * v_n
    assert out.spin == pytest.approx(2.5 * loss, rel=0.01)  # the angular impulse of the same force
    assert 1.0 < loss / coulomb < 1.4  # measured 1.27-1.34: the attractive tail of the damped force


@pytest.mark.parametrize("restitution", [0.01, 0.06])
def test_without_the_attractive_tail_the_sliding_impulse_is_exactly_coulomb(restitution):
    config = config_at(restitution)
    model = contact.contact_model(config, extra=" limit_damping")
    out = contact.impact(config, V_WALL, 4 * V_WALL, model=model)
    effective_e = out.normal / V_WALL
    assert effective_e > restitution + 0.1  # the price of limit_damping: a livelier bounce (0.17-0.22)
    assert 4 * V_WALL - out.tangential == pytest.approx(
        config.friction * (1 + effective_e) * V_WALL, rel=0.005
    )


@pytest.mark.parametrize("restitution", [0.01, 0.06, 0.5])
@pytest.mark.parametrize("speed", [0.01, 0.1, 1.0])
@engines
def test_normal_restitution_equals_e_at_every_speed(restitution, speed, engine):
    out = contact.impact(config_at(restitution, engine), speed, 0.0)
    assert out.normal / speed == pytest.approx(restitution, rel=0.01)
    assert out.tangential == 0.0 and out.spin == 0.0


@engines
def test_grain_pair_restitution_equals_e(engine):
    out = contact.impact(config_at(0.06, engine), V_PAIR, 0.0, wall=False)
    assert out.normal / V_PAIR == pytest.approx(0.06, rel=0.01)


@pytest.mark.parametrize("pull", [0.1, 0.5])
@engines
def test_sticking_contact_has_the_mindlin_stiffness(pull, engine):
    config = config_at(0.01, engine)
    normal = 1e-3  # N: about six large-grain weights, a grain a few layers deep
    radius = config.d_large / 2
    stiffness, overlap = contact.sticking_stiffness(config, normal, pull * config.friction * normal)
    assert overlap == pytest.approx(contact.hertz_overlap(config, normal, radius), rel=1e-3)
    e_star, g_star = contact.effective_moduli(config)
    expected = 8 * g_star * math.sqrt(radius * overlap)  # k_t = 8 G* a, a = sqrt(R delta)
    assert stiffness == pytest.approx(expected, rel=0.01)


def test_tangential_damping_ratio_matches_liggghts():
    # gamma_t / gamma_n = sqrt(S_t / S_n) = sqrt(4 G* / E*) for like materials
    config = config_at(0.01)
    e_star, g_star = contact.effective_moduli(config)
    assert contact.tangential_damping_ratio(0.45) == pytest.approx(math.sqrt(4 * g_star / e_star), rel=1e-12)
    assert contact.tangential_damping_ratio(0.45) == pytest.approx(0.8424, abs=1e-4)


@engines
def test_the_deck_loads_the_tangential_force_incrementally(engine):
    """Under a no-slip load cycle with F_t in quadrature with F_n, a law with dF_t = k_t(delta) dx
    (Mindlin-Deresiewicz without slip; the deck's `mindlin/force`) walks the grain by the loop
    integral of dF_t / k_t each cycle: a ratchet of about 0.6 of F_t's elastic amplitude."""
    config = config_at(0.06, engine)
    theory = contact.incremental_cycle_drift(config)
    assert theory < 0
    assert contact.load_cycle_drift(config) == pytest.approx(theory, rel=0.05)


def test_a_displacement_history_does_not_ratchet():
    """`tangential mindlin` stores the displacement (F_t = k_t(delta) x, LIGGGHTS's form): the same
    cycle returns the grain to where it started, within 5 % of the incremental law's step."""
    config = config_at(0.06)
    drift = contact.load_cycle_drift(config, tangential="mindlin")
    assert abs(drift) < 0.05 * abs(contact.incremental_cycle_drift(config))
