"""Checks of the reference solutions themselves (tests/reference_solutions.py).

These tests do not touch the simulator: they make sure the references it is verified against
are right, by limits (slender beam, v -> 0, kv -> 0, kv -> inf), by independent methods
(Rayleigh-Ritz eigenvalues, direct numerical integration of the modal equations, a closed-form
base-excited oscillator), by convergence, and by published values where available.
"""

import numpy as np
import pytest
from numpy.polynomial import legendre
from scipy.integrate import solve_ivp
from scipy.linalg import eigh

import reference_solutions as ref

pytestmark = [pytest.mark.physics]

# --- Biggs (1964) / Yang & Yau (1997) sprung-mass benchmark --------------------------------
BIGGS = dict(L=25.0, EI=2.87e9 * 2.90, m_per_length=2303.0, Mv=5750.0, kv=1.595e6,
             v=100.0 / 3.6)
G_ACC = 9.81


def static_midspan(P, L, EI):
    """Closed-form static midspan deflection under a downward midspan point load (upward +)."""
    return -P * L**3 / (48.0 * EI)


def static_midspan_modal(P, L, EI, n_modes):
    """Same, from the first n_modes terms of the sine series (what an n_modes model tends to)."""
    n = np.arange(1, n_modes + 1, dtype=float)
    return -2.0 * P * L**3 / (np.pi**4 * EI) * np.sum(np.sin(n * np.pi / 2) ** 2 / n**4)


def omega1(L, EI, m):
    return (np.pi / L) ** 2 * np.sqrt(EI / m)


# =============================================================================================
# (a) Timoshenko / Euler-Bernoulli frequencies
# =============================================================================================

STEEL = dict(E=2.1e11, nu=0.3, rho=7800.0, kappa=5.0 / 6.0)


def _rect(h, b):
    return b * h, b * h**3 / 12.0


def test_euler_bernoulli_frequencies_formula():
    # f_1 of the Biggs beam: (pi/L)^2 sqrt(EI/m) / 2pi = 4.7779 Hz, f_n = n^2 f_1.
    f = ref.euler_bernoulli_simply_supported_frequencies_hz(BIGGS["EI"], BIGGS["m_per_length"],
                                                            BIGGS["L"], 4)
    assert f[0] == pytest.approx(4.7779, abs=5e-4)
    np.testing.assert_allclose(f / f[0], [1, 4, 9, 16], rtol=1e-14)


def test_timoshenko_tends_to_euler_bernoulli_for_slender_beam():
    E, nu, rho, kappa = STEEL["E"], STEEL["nu"], STEEL["rho"], STEEL["kappa"]
    G = E / (2 * (1 + nu))
    h = 0.1
    for slenderness, tol in [(1e4, 1e-6), (1e3, None)]:
        L = slenderness * h
        A, I = _rect(h, 0.05)
        ft = ref.timoshenko_simply_supported_frequencies_hz(E, G, kappa, A, I, rho, L, 3)
        fe = ref.euler_bernoulli_simply_supported_frequencies_hz(E * I, rho * A, L, 3)
        deficit = 1.0 - ft / fe
        assert np.all(deficit > 0.0)
        if tol is not None:
            assert np.max(np.abs(deficit)) < tol
        else:
            # At L/h = 1000 the Timoshenko correction (~1.7e-6 for mode 1 of a rectangle) is
            # *larger* than 1e-6, so instead check it against its asymptotic first-order value
            # 1 - w_T/w_EB = (k r)^2 (1 + E/(kappa G)) / 2 + O((k r)^4).
            k = np.arange(1, 4) * np.pi / L
            r2 = I / A
            first_order = 0.5 * k**2 * r2 * (1.0 + E / (kappa * G))
            np.testing.assert_allclose(deficit, first_order, rtol=1e-3)
            assert np.all(deficit < 2e-5)


def test_timoshenko_lower_than_euler_bernoulli_and_rayleigh_for_stubby_beam():
    E, nu, rho, kappa = STEEL["E"], STEEL["nu"], STEEL["rho"], STEEL["kappa"]
    G = E / (2 * (1 + nu))
    h, L = 0.5, 2.5  # L/h = 5
    A, I = _rect(h, 0.3)
    n = np.arange(1, 6)
    k = n * np.pi / L
    ft = ref.timoshenko_simply_supported_frequencies_hz(E, G, kappa, A, I, rho, L, 5)
    fe = ref.euler_bernoulli_simply_supported_frequencies_hz(E * I, rho * A, L, 5)
    # Rayleigh beam (rotary inertia only), closed form (Han, Benaroya & Wei 1999):
    fr = np.sqrt(E * I * k**4 / (rho * A * (1 + (I / A) * k**2))) / (2 * np.pi)
    assert np.all(ft < fr) and np.all(fr < fe)
    assert ft[0] / fe[0] < 0.97  # a clear, not marginal, reduction at L/h = 5
    assert np.all(np.diff(ft / fe) < 0)  # the reduction grows with mode number


def test_timoshenko_infinite_shear_stiffness_gives_rayleigh_beam():
    E, rho, kappa = STEEL["E"], STEEL["rho"], STEEL["kappa"]
    h, L = 0.5, 2.5
    A, I = _rect(h, 0.3)
    k = np.arange(1, 6) * np.pi / L
    fr = np.sqrt(E * I * k**4 / (rho * A * (1 + (I / A) * k**2))) / (2 * np.pi)
    ft = ref.timoshenko_simply_supported_frequencies_hz(E, 1e10 * E, kappa, A, I, rho, L, 5)
    np.testing.assert_allclose(ft, fr, rtol=1e-8)


def test_timoshenko_matches_code_aster_dimensionless_form():
    """Same root in the dimensionless form printed in code_aster validation doc v2.04.302."""
    E, nu, rho, kappa = STEEL["E"], STEEL["nu"], STEEL["rho"], STEEL["kappa"]
    G = E / (2 * (1 + nu))
    # (rtol 1e-7 for the slender case: the printed form subtracts nearly equal numbers there)
    for h, L, rtol in [(0.2, 2.0, 1e-11), (0.5, 2.5, 1e-11), (0.05, 10.0, 1e-7)]:
        A, I = h * h, h**4 / 12
        g = E * I / (kappa * A * G * L**2)
        j = I / (A * L**2)
        lam = np.arange(1, 7) * np.pi
        Om = ((g + j) * lam**2 + 1
              - np.sqrt((g - j) ** 2 * lam**4 + 2 * (g + j) * lam**2 + 1)) / (2 * g * j)
        f_doc = np.sqrt(Om * E * I / (rho * A * L**4)) / (2 * np.pi)
        ft = ref.timoshenko_simply_supported_frequencies_hz(E, G, kappa, A, I, rho, L, 6)
        np.testing.assert_allclose(ft, f_doc, rtol=rtol)


def test_timoshenko_published_benchmark_values():
    """code_aster validation manual, test v2.04.302 ("Benchmark solution" page), analytical
    Timoshenko bending frequencies 115.7, 442.2, 931.6, 1534.0 Hz (and extension 648.6 Hz).

    Only the results page of that document was available; the input data used here
    (L = 2 m, 0.2 m x 0.2 m square section, E = 2.1e11 Pa, nu = 0.3, rho = 7800 kg/m^3,
    kappa = 5/6) are INFERRED: L and E/rho reproduce the quoted extension frequency
    f = sqrt(E/rho)/(4L) = 648.59 Hz exactly, and this section then reproduces the first three
    quoted bending values to all printed digits. The fourth (1534.0) comes out 1533.65 Hz.
    """
    E, nu, rho, kappa = STEEL["E"], STEEL["nu"], STEEL["rho"], STEEL["kappa"]
    L, h = 2.0, 0.2
    assert np.sqrt(E / rho) / (4 * L) == pytest.approx(648.6, abs=0.05)
    f = ref.timoshenko_simply_supported_frequencies_hz(E, E / (2 * (1 + nu)), kappa, h * h,
                                                       h**4 / 12, rho, L, 4)
    np.testing.assert_allclose(f[:3], [115.7, 442.2, 931.6], atol=0.05)
    assert f[3] == pytest.approx(1534.0, rel=5e-4)


def _timoshenko_ritz_frequencies_hz(E, G, kappa, A, I, rho, L, n_modes, n_poly=24):
    """Independent check: Rayleigh-Ritz with Legendre polynomials on the Timoshenko energies.

    U = 1/2 int [E I psi'^2 + kappa G A (w' - psi)^2] dx,  T = 1/2 int [rho A w^2 + rho I psi^2].
    w = (1 - xi^2) P_i(xi) satisfies w = 0 at both ends (the only essential condition of a
    simply supported Timoshenko beam; psi' = 0 is natural).
    """
    xi, wq = legendre.leggauss(2 * n_poly + 8)
    jac = L / 2.0
    d = 2.0 / L
    Pw, dPw, Pp, dPp = [], [], [], []
    for i in range(n_poly):
        c = np.zeros(i + 1)
        c[i] = 1.0
        p = legendre.legval(xi, c)
        dp = legendre.legval(xi, legendre.legder(c))
        Pw.append((1 - xi**2) * p)
        dPw.append(d * ((1 - xi**2) * dp - 2 * xi * p))
    for i in range(n_poly + 1):
        c = np.zeros(i + 1)
        c[i] = 1.0
        Pp.append(legendre.legval(xi, c))
        dPp.append(d * legendre.legval(xi, legendre.legder(c)))
    Pw, dPw, Pp, dPp = map(np.array, (Pw, dPw, Pp, dPp))
    W = wq * jac

    def gram(a, b):
        return (a * W) @ b.T

    kGA = kappa * G * A
    nw = n_poly
    K = np.block([[kGA * gram(dPw, dPw), -kGA * gram(dPw, Pp)],
                  [-kGA * gram(Pp, dPw), E * I * gram(dPp, dPp) + kGA * gram(Pp, Pp)]])
    M = np.block([[rho * A * gram(Pw, Pw), np.zeros((nw, n_poly + 1))],
                  [np.zeros((n_poly + 1, nw)), rho * I * gram(Pp, Pp)]])
    lam = eigh(K, M, eigvals_only=True, subset_by_index=[0, n_modes - 1])
    return np.sqrt(lam) / (2 * np.pi)


def test_timoshenko_matches_independent_ritz_solution():
    E, nu, rho, kappa = STEEL["E"], STEEL["nu"], STEEL["rho"], STEEL["kappa"]
    G = E / (2 * (1 + nu))
    for h, L in [(0.5, 2.5), (0.2, 2.0)]:
        A, I = _rect(h, 0.3)
        ft = ref.timoshenko_simply_supported_frequencies_hz(E, G, kappa, A, I, rho, L, 4)
        fz = _timoshenko_ritz_frequencies_hz(E, G, kappa, A, I, rho, L, 4)
        np.testing.assert_allclose(ft, fz, rtol=1e-8)


def test_timoshenko_brief_example_runs():
    E = 3.0e10
    f = ref.timoshenko_simply_supported_frequencies_hz(E, E / 2.4, 5 / 6, 4.0, 0.2733, 2500.0,
                                                       16.0, 3)
    fe = ref.euler_bernoulli_simply_supported_frequencies_hz(E * 0.2733, 2500.0 * 4.0, 16.0, 3)
    assert np.all(f < fe)
    np.testing.assert_allclose(f, [5.52785, 21.78631, 47.88396], rtol=1e-5)  # regression pin


# =============================================================================================
# (b) Constant moving force (Frýba)
# =============================================================================================

P_FORCE = 1.0e5


def _modal_ode_reference(t_out, P, v, L, EI, m, n_modes, zeta=0.0):
    """Direct numerical integration of the same modal ODEs (two segments: load on / off)."""
    n = np.arange(1, n_modes + 1, dtype=float)
    om = (n * np.pi / L) ** 2 * np.sqrt(EI / m)
    Om = n * np.pi * v / L
    F = -2.0 * P / (m * L)
    T = L / v

    def rhs(t, s, on):
        q, qd = s[:n_modes], s[n_modes:]
        f = F * np.sin(Om * t) if on else 0.0
        return np.concatenate([qd, f - 2 * zeta * om * qd - om**2 * q])

    atol = 1e-14 * P / (m * L * om[0] ** 2) * np.ones(2 * n_modes)
    atol[n_modes:] *= om[0]
    s0 = np.zeros(2 * n_modes)
    on_t = t_out[t_out <= T]
    s1 = solve_ivp(rhs, (0.0, T), s0, args=(True,), method="DOP853", rtol=1e-12, atol=atol,
                   t_eval=on_t, dense_output=True)
    q = [s1.y[:n_modes]]
    off_t = t_out[t_out > T]
    if off_t.size:
        s2 = solve_ivp(rhs, (T, off_t[-1]), s1.sol(T), args=(False,), method="DOP853",
                       rtol=1e-12, atol=atol, t_eval=off_t)
        q.append(s2.y[:n_modes])
    q = np.concatenate(q, axis=1)
    return np.sin(n * np.pi / 2) @ q


def test_moving_force_low_speed_static_limit():
    L, EI, m = BIGGS["L"], BIGGS["EI"], BIGGS["m_per_length"]
    v = 1e-5 * omega1(L, EI, m) * L / np.pi  # speed parameter alpha = pi v / (omega_1 L) = 1e-5
    w = ref.moving_force_deflection(L / 2, L / (2 * v), P_FORCE, v, L, EI, m, n_terms=200)
    ws = static_midspan(P_FORCE, L, EI)
    assert w < 0.0
    assert w / ws == pytest.approx(1.0, rel=1e-3)
    assert abs(w / ws - 1) < 1e-4  # actually ~alpha + 1e-8 truncation
    # the whole static influence line: w(L/2) with the load at x, vs the closed form
    x_load = np.linspace(0.5, L - 0.5, 13)
    w_line = ref.moving_force_deflection(L / 2, x_load / v, P_FORCE, v, L, EI, m, n_terms=200)
    a = np.minimum(x_load, L - x_load)
    exact = -P_FORCE * a * (3 * L**2 - 4 * a**2) / (48 * EI)
    np.testing.assert_allclose(w_line, exact, rtol=1e-4)


def test_moving_force_series_convergence():
    L, EI, m = BIGGS["L"], BIGGS["EI"], BIGGS["m_per_length"]
    for v in [BIGGS["v"], 80.0]:
        t = np.linspace(0.0, 1.5 * L / v, 3001)
        p100 = ref.moving_force_deflection(L / 2, t, P_FORCE, v, L, EI, m, n_terms=100).min()
        p400 = ref.moving_force_deflection(L / 2, t, P_FORCE, v, L, EI, m, n_terms=400).min()
        assert abs(p100 - p400) < 1e-6 * abs(p400)


def test_moving_force_continuity_when_load_leaves():
    L, EI, m = BIGGS["L"], BIGGS["EI"], BIGGS["m_per_length"]
    v = BIGGS["v"]
    T = L / v
    x = np.linspace(0.0, L, 11)
    for zeta in [0.0, 0.03]:
        peak = np.abs(ref.moving_force_deflection(L / 2, np.linspace(0, 2 * T, 801), P_FORCE, v,
                                                  L, EI, m, 200, zeta)).max()
        eps = 1e-9 * T
        wm = ref.moving_force_deflection(x, T - eps, P_FORCE, v, L, EI, m, 200, zeta)
        wp = ref.moving_force_deflection(x, T + eps, P_FORCE, v, L, EI, m, 200, zeta)
        assert np.max(np.abs(wm - wp)) < 1e-7 * peak
        qm, qdm = ref.moving_force_modal_response(T - eps, P_FORCE, v, L, EI, m, 50, zeta)
        qp, qdp = ref.moving_force_modal_response(T + eps, P_FORCE, v, L, EI, m, 50, zeta)
        scale = np.max(np.abs(qdm))
        assert np.max(np.abs(qdm - qdp)) < 1e-6 * scale
    # before entry the beam is at rest
    assert np.all(ref.moving_force_deflection(x, -0.1, P_FORCE, v, L, EI, m) == 0.0)


@pytest.mark.parametrize("case", ["biggs_speed", "damped", "resonant"])
def test_moving_force_matches_direct_integration(case):
    L, EI, m = BIGGS["L"], BIGGS["EI"], BIGGS["m_per_length"]
    v, zeta = BIGGS["v"], 0.0
    if case == "damped":
        zeta = 0.02
    if case == "resonant":
        v = omega1(L, EI, m) * L / np.pi  # Omega_1 == omega_1 exactly
    n_modes = 6
    t = np.linspace(0.0, 2.0 * L / v, 1201)
    w_series = ref.moving_force_deflection(L / 2, t, P_FORCE, v, L, EI, m, n_modes, zeta)
    w_ode = _modal_ode_reference(t, P_FORCE, v, L, EI, m, n_modes, zeta)
    peak = np.max(np.abs(w_ode))
    assert np.max(np.abs(w_series - w_ode)) < 1e-6 * peak


def test_moving_force_resonance_is_continuous():
    L, EI, m = BIGGS["L"], BIGGS["EI"], BIGGS["m_per_length"]
    v_res = omega1(L, EI, m) * L / np.pi
    t = np.linspace(0.0, 1.5 * L / v_res, 301)
    w0 = ref.moving_force_deflection(L / 2, t * 1.0, P_FORCE, v_res, L, EI, m, 50)
    assert np.all(np.isfinite(w0))
    for dv in [1e-12, 1e-9, 1e-6]:
        for s in (-1, 1):
            v = v_res * (1 + s * dv)
            w = ref.moving_force_deflection(L / 2, t * v_res / v, P_FORCE, v, L, EI, m, 50)
            assert np.max(np.abs(w - w0)) < 20 * dv * np.max(np.abs(w0)) + 1e-14


def test_moving_force_small_damping_tends_to_undamped():
    L, EI, m, v = BIGGS["L"], BIGGS["EI"], BIGGS["m_per_length"], BIGGS["v"]
    t = np.linspace(0.0, 2.0 * L / v, 401)
    w0 = ref.moving_force_deflection(L / 2, t, P_FORCE, v, L, EI, m, 40, 0.0)
    w1 = ref.moving_force_deflection(L / 2, t, P_FORCE, v, L, EI, m, 40, 1e-8)
    assert np.max(np.abs(w1 - w0)) < 1e-7 * np.max(np.abs(w0))


def test_moving_force_broadcasting():
    L, EI, m, v = BIGGS["L"], BIGGS["EI"], BIGGS["m_per_length"], BIGGS["v"]
    x = np.linspace(0, L, 5)[:, None]
    t = np.linspace(0, 1.2 * L / v, 7)[None, :]
    w = ref.moving_force_deflection(x, t, P_FORCE, v, L, EI, m, 60)
    assert w.shape == (5, 7)
    for i in range(5):
        np.testing.assert_allclose(
            w[i], ref.moving_force_deflection(x[i, 0], t[0], P_FORCE, v, L, EI, m, 60),
            rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(w[[0, -1]], 0.0, atol=1e-18)  # supports


# =============================================================================================
# (c) Sprung mass (Biggs 1964; Yang & Yau 1997)
# =============================================================================================


BIGGS_PARAMETERS = {**BIGGS, "amplitude_m": 0.0, "wavelength_m": 1.0}
"""The Biggs case as the stored references name their inputs (ref.sprung_mass_parameters)."""


# The reference of the Biggs case with 20 and 40 modes (DOP853, rtol 1e-10, 4001 output times)
# takes minutes on a loaded machine: it is computed once into tests/data/sprung_mass_references.npz
# (tests/data/make_reference_solutions.py), which test_stored_references_are_what_this_module_computes
# holds to this module.
@pytest.fixture(scope="module")
def biggs_20():
    r = ref.stored_sprung_mass_reference("biggs_20", BIGGS_PARAMETERS)
    assert r["options"] == {"n_modes": 20}
    return r


@pytest.fixture(scope="module")
def biggs_40():
    r = ref.stored_sprung_mass_reference("biggs_40", BIGGS_PARAMETERS)
    assert r["options"] == {"n_modes": 40}
    return r


def test_sprung_mass_soft_spring_equals_moving_force():
    """kv -> 0: the contact force stays Mv g, so the beam sees a constant moving force."""
    p = dict(BIGGS, kv=1e-3)
    r = ref.moving_sprung_mass_reference(**p, n_modes=6, n_out=1001)
    w = ref.moving_force_deflection(p["L"] / 2, r["t"], p["Mv"] * G_ACC, p["v"], p["L"],
                                    p["EI"], p["m_per_length"], n_terms=6)
    assert np.max(np.abs(r["midspan_w"] - w)) < 1e-7 * np.max(np.abs(w))
    np.testing.assert_allclose(r["contact_force"], p["Mv"] * G_ACC, rtol=1e-9)


def test_sprung_mass_rigid_spring_follows_beam():
    p = dict(BIGGS, kv=1.595e9)  # 1000 x the benchmark spring
    L = p["L"]
    p["v"] = 1e-2 * omega1(L, p["EI"], p["m_per_length"]) * L / np.pi  # alpha = 0.01
    r = ref.moving_sprung_mass_reference(**p, n_modes=3, t_end=0.5 * L / p["v"], n_out=401,
                                         rtol=1e-9, atol=1e-13)
    scale = np.max(np.abs(r["contact_w"]))
    assert scale > 1e-3
    assert np.max(np.abs(r["mass_y"] - r["contact_w"])) < 1e-3 * scale


STATIC_LIMIT_CASES = [(3, 4e-3), (1, 1e-3), (1, 2.5e-4)]
"""(modes, speed parameter alpha) of the slow-speed limit; stored (tests/data/make_reference_solutions.py)."""


def static_limit_case_name(n_modes, alpha):
    return f"biggs_static_{n_modes}_modes_alpha_{alpha:g}"


def static_limit_case(n_modes, alpha):
    """(inputs, options) of the reference: the Biggs case at alpha = pi v / (omega_1 L), from entry
    until the mass is at midspan, output at both ends only (rtol 1e-9, atol 1e-13)."""
    v = alpha * omega1(BIGGS["L"], BIGGS["EI"], BIGGS["m_per_length"]) * BIGGS["L"] / np.pi
    T = BIGGS["L"] / v
    return ({**BIGGS_PARAMETERS, "v": v},
            {"n_modes": n_modes, "t_end": T / 2, "t_eval": [0.0, T / 2], "rtol": 1e-9, "atol": 1e-13})


def test_sprung_mass_static_limit():
    """v -> 0: midspan deflection with the mass at midspan -> static value.

    The explicit integrator's cost grows like n_modes^2 / speed, so this limit is checked with
    1 and 3 modes, whose static limits are the 1- and 3-term sine series (1.4 % and 0.23 %
    short of P L^3 / 48 EI); the dynamic error is of the order of the speed parameter
    alpha = pi v / (omega_1 L) (free vibration started as the mass enters). That the sine
    series sums to P L^3 / 48 EI is checked here and through the moving-force reference above.
    """
    L, EI = BIGGS["L"], BIGGS["EI"]
    P = BIGGS["Mv"] * G_ACC
    ws = static_midspan(P, L, EI)
    assert static_midspan_modal(P, L, EI, 1) / ws == pytest.approx(96 / np.pi**4, rel=1e-12)
    assert static_midspan_modal(P, L, EI, 3) / ws == pytest.approx(0.99770, abs=1e-5)
    assert static_midspan_modal(P, L, EI, 20) / ws == pytest.approx(1.0, abs=3e-5)
    for n_modes, alpha in STATIC_LIMIT_CASES:
        parameters, options = static_limit_case(n_modes, alpha)
        r = ref.stored_sprung_mass_reference(static_limit_case_name(n_modes, alpha), parameters)
        assert r["options"] == options
        assert r["t"][-1] == pytest.approx(0.5 * L / parameters["v"], rel=1e-12)      # mass at midspan
        err = abs(r["midspan_w"][-1] / static_midspan_modal(P, L, EI, n_modes) - 1)
        assert err < alpha
    assert err < 1e-3


def test_sprung_mass_mode_convergence(biggs_20, biggs_40):
    p20, p40 = biggs_20["midspan_w"].min(), biggs_40["midspan_w"].min()
    assert abs(p20 - p40) < 1e-4 * abs(p40)
    assert np.max(np.abs(biggs_20["midspan_w"] - biggs_40["midspan_w"])) < 1e-4 * abs(p40)
    a20, a40 = np.abs(biggs_20["mass_acc"]).max(), np.abs(biggs_40["mass_acc"]).max()
    assert abs(a20 - a40) < 1e-3 * a40


def test_sprung_mass_biggs_yang_yau_case(biggs_20):
    r = biggs_20
    L, EI = BIGGS["L"], BIGGS["EI"]
    ws = static_midspan(BIGGS["Mv"] * G_ACC, L, EI)
    assert ws == pytest.approx(-2.2062e-3, rel=1e-4)  # Mv g L^3 / 48 EI = 2.206 mm
    peak = r["midspan_w"].min()
    i = np.argmin(r["midspan_w"])
    assert peak < ws  # dynamic amplification ...
    assert 1.0 < peak / ws < 1.2  # ... but a modest one at alpha ~ 0.12
    assert 0.3 < r["t"][i] / r["t"][-1] < 0.6
    # Regression pins of the values computed by this reference (20 modes, DOP853 rtol 1e-10);
    # no published number was found to compare with (see the report / module docstring).
    assert peak == pytest.approx(-2.40730e-3, rel=1e-4)
    assert np.abs(r["mass_acc"]).max() == pytest.approx(0.14797, rel=1e-3)
    assert np.all(r["contact_force"] > 0)  # contact is never lost in this case
    assert r["mass_y"][0] == 0.0 and r["contact_force"][0] == pytest.approx(BIGGS["Mv"] * G_ACC)


def test_sprung_mass_acceleration_is_consistent(biggs_20):
    r = biggs_20
    dt = r["t"][1] - r["t"][0]
    acc_fd = np.gradient(r["mass_v"], dt, edge_order=2)
    scale = np.abs(r["mass_acc"]).max()
    assert np.max(np.abs(acc_fd[2:-2] - r["mass_acc"][2:-2])) < 1e-3 * scale
    vel_fd = np.gradient(r["mass_y"], dt, edge_order=2)
    assert np.max(np.abs(vel_fd[2:-2] - r["mass_v"][2:-2])) < 1e-3 * np.abs(r["mass_v"]).max()


def test_sprung_mass_constant_profile_offset_is_a_shift():
    p = dict(BIGGS)
    base = ref.moving_sprung_mass_reference(**p, n_modes=3, n_out=1001)
    c = 0.004
    shifted = ref.moving_sprung_mass_reference(**p, n_modes=3, n_out=1001,
                                               profile=lambda x: c * np.ones_like(x))
    assert shifted["mass_y"][0] == pytest.approx(c)
    np.testing.assert_allclose(shifted["mass_y"] - c, base["mass_y"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(shifted["midspan_w"], base["midspan_w"], rtol=0, atol=1e-11)
    np.testing.assert_allclose(shifted["contact_force"], base["contact_force"], rtol=1e-8)


def test_sprung_mass_profile_on_stiff_beam_is_base_excitation():
    """Nearly rigid beam, no gravity: the mass is a base-excited oscillator, y'' + wv^2 y =
    wv^2 r(v t), r = a sin(2 pi x / lam), closed form from rest. Checks the profile's sign."""
    a, lam = 1e-3, 5.0
    p = dict(BIGGS, EI=BIGGS["EI"] * 1e4)  # beam 100x higher in frequency, w/r ~ 1e-5
    r = ref.moving_sprung_mass_reference(**p, n_modes=1, g=0.0, n_out=1001,
                                         profile=lambda x: a * np.sin(2 * np.pi * x / lam))
    wv = np.sqrt(p["kv"] / p["Mv"])
    Om = 2 * np.pi * p["v"] / lam
    t = r["t"]
    y_exact = a * wv**2 / (wv**2 - Om**2) * (np.sin(Om * t) - Om / wv * np.sin(wv * t))
    amp = np.max(np.abs(y_exact))
    assert np.max(np.abs(r["mass_y"] - y_exact)) < 2e-4 * amp
    assert np.max(np.abs(r["contact_w"])) < 1e-4 * a


def test_sprung_mass_rejects_t_end_beyond_exit():
    with pytest.raises(ValueError):
        ref.moving_sprung_mass_reference(**BIGGS, n_modes=1, t_end=1.01 * BIGGS["L"] / BIGGS["v"])


# =============================================================================================
# (d) The stored references (tests/data/sprung_mass_references.npz)
# =============================================================================================


def test_stored_references_are_what_this_module_computes():
    """The file tests/data/make_reference_solutions.py writes: its cheap case (the Biggs beam, 3
    modes) recomputed here is the stored one; the 30-mode cases have the sizes the verification
    uses; a case asked for with other inputs is refused."""
    stored = ref.stored_sprung_mass_reference("cheap_biggs")
    assert stored["parameters"] == pytest.approx(BIGGS_PARAMETERS, rel=1e-12)
    again = ref.sprung_mass_case(stored["parameters"], stored["options"])
    for key in ref.OUTPUT_KEYS:
        assert stored[key].shape == again[key].shape == (stored["options"]["n_out"],)
        assert np.max(np.abs(stored[key] - again[key])) <= 1e-9 * np.max(np.abs(again[key])), key
    names = ["biggs_20", "biggs_40", "cheap_biggs", "sprung_mass_biggs", "sprung_mass_sinusoidal"]
    names += [static_limit_case_name(n, a) for n, a in STATIC_LIMIT_CASES]
    assert ref.stored_case_names() == sorted(names)
    for name in ("sprung_mass_biggs", "sprung_mass_sinusoidal"):
        case = ref.stored_sprung_mass_reference(name)
        assert case["options"] == {"n_modes": 30, "n_out": 9001} and case["t"].shape == (9001,)
        assert case["t"][0] == 0.0 and case["t"][-1] == pytest.approx(case["parameters"]["L"] / case["parameters"]["v"])
    assert ref.stored_sprung_mass_reference("sprung_mass_sinusoidal")["parameters"]["amplitude_m"] > 0.0
    with pytest.raises(ValueError, match="make_reference_solutions.py"):
        ref.stored_sprung_mass_reference("cheap_biggs", {**stored["parameters"], "v": 30.0})
