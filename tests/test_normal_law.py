"""Two linked spheres pulled apart and pushed back: the normal law of MODEL.md §4."""
import numpy as np
import pytest

import dem_warp as dw
from dem_warp.scene.materials import PACKING_MICRO_MACRO, THESIS_MICRO_MACRO
from helpers import R, pair_model, set_kinematics
from dem_warp.kernels.constants import BROKEN, CONTACT, COHESIVE, SOFTENING

ZETA = 2.0
MAT = dw.MORTAR.with_(softening=ZETA)


def reference_law(path, k_n, u_e, zeta):
    """float64 piecewise law along a stretch path: envelope, secant memory, rupture, contact."""
    u_max, broken, revived, out = 0.0, False, False, []
    u_r = (1 + zeta) * u_e
    for un in path:
        if broken and not revived:
            if un <= 0.0:
                revived = True
            else:
                out.append(0.0)
                continue
        if revived:
            out.append(k_n * un if un < 0 else 0.0)
            continue
        if un <= 0:
            out.append(k_n * un)
        elif un >= u_r:
            broken = True
            out.append(0.0)
        else:
            env = (lambda x: k_n * x if x <= u_e else k_n / zeta * (u_r - x))
            if un >= u_max:
                u_max = un
                out.append(env(un))
            else:
                out.append(env(u_max) / u_max * un)
    return np.array(out)


def test_pull_apart_follows_the_law():
    model = pair_model(MAT)
    sim = dw.Simulator(model, contacts=False, damping=0.0)
    k_n = float(model.links.k_n.numpy()[0])
    s_int = np.pi * R ** 2
    u_e = s_int * MAT.tensile_strength / k_n
    # elastic slope, past the peak, unload on the secant, compress, reload, rupture, contact
    legs = [(0, 1.0), (1.0, 1.8), (1.8, 0.5), (0.5, -0.5), (-0.5, 1.8), (1.8, 2.5), (2.5, 3.2), (3.2, 0.5),
            (0.5, -0.3)]
    path = np.concatenate([np.linspace(a, b, 40, endpoint=False) for a, b in legs] + [[-0.3]]) * u_e
    f_sim, states = [], []
    for un in path:
        set_kinematics(sim.state, u=[[0, 0, 0], [un, 0, 0]])
        sim.evaluate_forces()
        f_sim.append(-sim.state.force.numpy()[1, 0])  # tension positive: -(force on b) . n
        states.append(int(sim.state.link_state.numpy()[0]))
    f_ref = reference_law(path, k_n, u_e, ZETA)
    peak = s_int * MAT.tensile_strength
    assert np.max(np.abs(np.array(f_sim) - f_ref)) < 1e-5 * peak
    # the peak is S_int T at u_e, and softening reaches zero at D_max = D_eq + (1 + zeta) u_e
    assert np.max(f_sim) == pytest.approx(peak, rel=1e-3)
    assert states[0] == COHESIVE and SOFTENING in states
    i_break = next(i for i, s in enumerate(states) if s == BROKEN)
    assert path[i_break] >= (1 + ZETA) * u_e * (1 - 1e-6)
    assert path[i_break - 1] < (1 + ZETA) * u_e
    # once broken: no tension, and revived as a contact only when D_ab <= D_eq
    assert all(abs(f) < 1e-6 * peak for f, p in zip(f_sim[i_break:], path[i_break:]) if p > 0)
    assert states[-1] == CONTACT
    assert f_sim[-1] == pytest.approx(k_n * -0.3 * u_e, rel=1e-4)


def test_secant_unloading_returns_to_origin():
    model = pair_model(MAT)
    sim = dw.Simulator(model, contacts=False, damping=0.0)
    k_n = float(model.links.k_n.numpy()[0])
    u_e = np.pi * R ** 2 * MAT.tensile_strength / k_n
    for un in np.linspace(0, 2.0 * u_e, 50):
        set_kinematics(sim.state, u=[[0, 0, 0], [un, 0, 0]])
        sim.evaluate_forces()
    f_top = -sim.state.force.numpy()[1, 0]
    secant = f_top / (2.0 * u_e)
    for frac in (0.75, 0.5, 0.25, 0.0):
        set_kinematics(sim.state, u=[[0, 0, 0], [frac * 2.0 * u_e, 0, 0]])
        sim.evaluate_forces()
        assert -sim.state.force.numpy()[1, 0] == pytest.approx(secant * frac * 2.0 * u_e, rel=1e-4, abs=1e-9)
    assert sim.state.link_u_max.numpy()[0] == pytest.approx(2.0 * u_e, rel=1e-5)


def test_brittle_link_breaks_at_peak():
    mat = dw.MORTAR.with_(softening=0.0)
    model = pair_model(mat)
    sim = dw.Simulator(model, contacts=False, damping=0.0)
    k_n = float(model.links.k_n.numpy()[0])
    u_e = np.pi * R ** 2 * mat.tensile_strength / k_n
    set_kinematics(sim.state, u=[[0, 0, 0], [0.999 * u_e, 0, 0]])
    sim.evaluate_forces()
    assert sim.state.link_state.numpy()[0] == COHESIVE
    set_kinematics(sim.state, u=[[0, 0, 0], [1.001 * u_e, 0, 0]])
    sim.evaluate_forces()
    assert sim.state.link_state.numpy()[0] == BROKEN
    assert np.all(sim.state.force.numpy() == 0.0)


@pytest.mark.parametrize("constants", [THESIS_MICRO_MACRO, PACKING_MICRO_MACRO])
def test_stiffness_is_the_micro_macro_relation(constants):
    model = pair_model(dw.ROCK, radii=(R, 0.6 * R), micro_macro=constants)
    E, nu = dw.ROCK.young, dw.ROCK.poisson
    a, b, g = constants.alpha, constants.beta, constants.gamma
    s_int = np.pi * (0.6 * R) ** 2
    d_eq = 1.6 * R
    k_n = E * s_int / d_eq * (1 + a) / (b * (1 + nu) + g * (1 - a * nu))
    assert model.links.k_n.numpy()[0] == pytest.approx(k_n, rel=1e-6)
    assert model.links.k_s.numpy()[0] == pytest.approx(k_n * (1 - a * nu) / (1 + nu), rel=1e-6)
    assert model.links.s_int.numpy()[0] == pytest.approx(s_int, rel=1e-6)
