"""Independent reference solutions for the verification tests.

Everything here is written from the textbook equations, in plain numpy/scipy, and shares no
code with the simulator packages under ``ros2_ws/src``: it exists so that the simulator can be
checked against something it did not compute itself.

Conventions (all functions)
---------------------------
* SI units throughout (m, s, kg, N, Pa, rad/s, Hz).
* Vertical displacement ``w`` is UPWARD positive, so a beam under gravity loads deflects to
  negative ``w``.
* A downward load is given by its magnitude ``P > 0`` and acts downward.
* Time ``t = 0`` is the instant the load (or the contact point of the vehicle) enters the beam
  at ``x = 0``; it then moves at constant speed ``v`` toward ``x = L`` and leaves at
  ``t = L / v``.
* Beams are simply supported (pinned at ``x = 0`` and ``x = L``); the Euler-Bernoulli mode
  shapes are ``sin(n pi x / L)``, with modal mass ``m L / 2``.

References
----------
* Timoshenko, S. P., Young, D. H., Weaver, W. (1974) *Vibration Problems in Engineering*, 4th
  ed., Wiley (Timoshenko beam, simply supported frequency equation).
* Han, S. M., Benaroya, H., Wei, T. (1999) Dynamics of transversely vibrating beams using four
  engineering theories, *J. Sound Vib.* 225(5), 935-988 (Euler-Bernoulli, Rayleigh, shear and
  Timoshenko beams; hinged-hinged frequency equations).
* Frýba, L. (1972/1999) *Vibration of Solids and Structures under Moving Loads*, Noordhoff /
  Thomas Telford, ch. 1 (constant force moving over a simply supported beam).
* Biggs, J. M. (1964) *Introduction to Structural Dynamics*, McGraw-Hill, sec. 8.5 (sprung
  mass crossing a simply supported beam).
* Yang, Y. B., Yau, J. D. (1997) Vehicle-bridge interaction element for dynamic analysis,
  *J. Struct. Eng. (ASCE)* 123(11), 1512-1518 (the sprung-mass benchmark: L = 25 m,
  E = 2.87 GPa, I = 2.90 m^4, m = 2303 kg/m, Mv = 5750 kg, kv = 1595 kN/m, v = 100 km/h).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = [
    "euler_bernoulli_simply_supported_frequencies_hz",
    "timoshenko_simply_supported_frequencies_hz",
    "moving_force_modal_response",
    "moving_force_deflection",
    "moving_sprung_mass_reference",
    "sprung_mass_parameters",
    "sprung_mass_case",
    "stored_sprung_mass_reference",
]

_TWO_PI = 2.0 * np.pi

# Argument checks shared with the sprung-mass reference (numpy only, like this module).
from ttbi_studies.sprung_mass_reference import _mode_numbers, _positive  # noqa: E402


# ---------------------------------------------------------------------------------------------
# 1. Natural frequencies
# ---------------------------------------------------------------------------------------------


def euler_bernoulli_simply_supported_frequencies_hz(EI, m_per_length, L, n_modes):
    """First ``n_modes`` natural frequencies (Hz) of a simply supported Euler-Bernoulli beam.

    ``omega_n = (n pi / L)**2 * sqrt(EI / m)``, ``f_n = omega_n / (2 pi)``
    (e.g. Timoshenko, Young & Weaver 1974; Biggs 1964, table 4.1). Mode shapes
    ``sin(n pi x / L)``.

    Parameters: EI bending stiffness (N m^2), m_per_length mass per unit length (kg/m), L span (m).
    """
    _positive(EI=EI, m_per_length=m_per_length, L=L)
    n = _mode_numbers(n_modes)
    k = n * np.pi / L
    return k**2 * np.sqrt(EI / m_per_length) / _TWO_PI


def timoshenko_simply_supported_frequencies_hz(E, G, kappa, A, I, rho, L, n_modes):
    """First ``n_modes`` flexural natural frequencies (Hz) of a simply supported Timoshenko beam.

    Model (Timoshenko 1921; Timoshenko, Young & Weaver 1974; Han, Benaroya & Wei 1999), with
    ``w`` the deflection and ``psi`` the cross-section rotation::

        rho A w_tt   = kappa G A (w_xx - psi_x)
        rho I psi_tt = E I psi_xx + kappa G A (w_x - psi)

    Simply supported ends (w = 0, psi_x = 0) are satisfied exactly by
    ``w = W sin(k x)``, ``psi = Psi cos(k x)`` with ``k = n pi / L``; the determinant of the
    resulting 2x2 system gives, for each n, the quadratic in ``lambda = omega**2``::

        (rho**2 A I) lambda**2
          - rho A (E I k**2 + kappa G I k**2 + kappa G A) lambda
          + kappa G A E I k**4 = 0

    The lower root (flexural branch; the upper root is the "second spectrum", a shear mode)
    is returned. It is computed as ``2c / (b + sqrt(b**2 - 4ac))``, which has no cancellation,
    and it tends to the Euler-Bernoulli value ``E I k**4 / (rho A)`` as ``G -> inf`` and
    ``rho I -> 0``. The same root, in dimensionless form
    ``Omega = rho A L^4 omega^2 / (E I)``, ``j = I / (A L^2)``, ``g = E I / (kappa A G L^2)``:
    ``Omega_n = [(g + j) lam^2 + 1 - sqrt((g - j)^2 lam^4 + 2 (g + j) lam^2 + 1)] / (2 g j)``,
    ``lam = n pi``, is used in the code_aster validation manual (test v2.04.302).

    Parameters: E Young's modulus (Pa), G shear modulus (Pa), kappa shear coefficient (-),
    A area (m^2), I second moment of area (m^4; used for both bending stiffness and rotary
    inertia), rho density (kg/m^3), L span (m).
    """
    _positive(E=E, G=G, kappa=kappa, A=A, I=I, rho=rho, L=L)
    n = _mode_numbers(n_modes)
    k2 = (n * np.pi / L) ** 2
    kGA = kappa * G * A
    a = rho * rho * A * I
    b = rho * A * (E * I * k2 + kappa * G * I * k2 + kGA)
    c = kGA * E * I * k2 * k2
    disc = b * b - 4.0 * a * c  # = (rho A)^2 [(E I k^2 - kGI k^2 - kGA)^2 + ...] >= 0
    omega2 = 2.0 * c / (b + np.sqrt(np.maximum(disc, 0.0)))
    return np.sqrt(omega2) / _TWO_PI


# ---------------------------------------------------------------------------------------------
# 2. Constant force moving over a simply supported Euler-Bernoulli beam
# ---------------------------------------------------------------------------------------------


def _forced_undamped(t, omega, Omega, F):
    """q'' + omega^2 q = F sin(Omega t), q(0) = q'(0) = 0, for 0 <= t.

    Exact solution ``F / (omega^2 - Omega^2) * (sin(Omega t) - (Omega / omega) sin(omega t))``
    rewritten with sum-to-product identities so that it stays exact (no cancellation, no
    division by zero) at and near resonance omega == Omega::

        q  = F [ sin(omega t) / omega - t cos(s t / 2) sinc_(d t / 2) ] / s
        q' = F Omega t sin(s t / 2) sinc_(d t / 2) / s

    with ``s = omega + Omega``, ``d = omega - Omega`` and ``sinc_(u) = sin(u) / u``; at
    resonance this is ``F (sin(omega t) - omega t cos(omega t)) / (2 omega^2)``.
    """
    s = omega + Omega
    d = omega - Omega
    sinc = np.sinc(d * t / (2.0 * np.pi))  # numpy sinc(x) = sin(pi x)/(pi x)
    q = F * (np.sin(omega * t) / omega - t * np.cos(0.5 * s * t) * sinc) / s
    qd = F * Omega * t * np.sin(0.5 * s * t) * sinc / s
    return q, qd


def _forced_damped(t, omega, zeta, Omega, F):
    """q'' + 2 zeta omega q' + omega^2 q = F sin(Omega t), q(0) = q'(0) = 0, 0 < zeta < 1.

    Closed form: steady state ``A sin + B cos`` with
    ``A = F (omega^2 - Omega^2) / D``, ``B = -2 zeta omega Omega F / D``,
    ``D = (omega^2 - Omega^2)^2 + (2 zeta omega Omega)^2`` plus the damped transient
    ``exp(-zeta omega t) (C1 cos(omega_d t) + C2 sin(omega_d t))`` fixed by the rest initial
    conditions (e.g. Chopra, *Dynamics of Structures*, sec. 3.2).
    """
    wd = omega * np.sqrt(1.0 - zeta * zeta)
    D = (omega * omega - Omega * Omega) ** 2 + (2.0 * zeta * omega * Omega) ** 2
    A = F * (omega * omega - Omega * Omega) / D
    B = -2.0 * zeta * omega * Omega * F / D
    C1 = -B
    C2 = (zeta * omega * C1 - A * Omega) / wd
    e = np.exp(-zeta * omega * t)
    cw, sw = np.cos(wd * t), np.sin(wd * t)
    cO, sO = np.cos(Omega * t), np.sin(Omega * t)
    q = A * sO + B * cO + e * (C1 * cw + C2 * sw)
    qd = (A * Omega * cO - B * Omega * sO
          + e * ((-zeta * omega * C1 + wd * C2) * cw + (-zeta * omega * C2 - wd * C1) * sw))
    return q, qd


def _free(tau, omega, zeta, q0, qd0):
    """Free (damped) vibration from q(0) = q0, q'(0) = qd0, tau >= 0 (exact)."""
    wd = omega * np.sqrt(1.0 - zeta * zeta)
    e = np.exp(-zeta * omega * tau)
    c, s = np.cos(wd * tau), np.sin(wd * tau)
    b = (qd0 + zeta * omega * q0) / wd
    q = e * (q0 * c + b * s)
    qd = e * ((-zeta * omega * q0 + wd * b) * c + (-zeta * omega * b - wd * q0) * s)
    return q, qd


def _modal_response(t, n, P, v, L, EI, m_per_length, zeta):
    """q_n(t), q_n'(t) for the mode numbers in the 1-D array ``n``; shape (len(n),) + t.shape."""
    t = np.asarray(t, dtype=float)
    n = np.asarray(n, dtype=float).reshape((-1,) + (1,) * t.ndim)
    omega = (n * np.pi / L) ** 2 * np.sqrt(EI / m_per_length)
    Omega = n * np.pi * v / L
    F = -2.0 * P / (m_per_length * L)
    T = L / v

    def forced(tt):
        if zeta == 0.0:
            return _forced_undamped(tt, omega, Omega, F)
        return _forced_damped(tt, omega, zeta, Omega, F)

    q, qd = forced(np.clip(t, 0.0, T))
    after = t > T
    if np.any(after):
        qT, qdT = forced(np.full(t.shape, T))
        qf, qdf = _free(np.maximum(t - T, 0.0), omega, zeta, qT, qdT)
        q = np.where(after, qf, q)
        qd = np.where(after, qdf, qd)
    before = t < 0.0
    if np.any(before):
        q = np.where(before, 0.0, q)
        qd = np.where(before, 0.0, qd)
    shape = (n.shape[0],) + t.shape
    return np.broadcast_to(q, shape).copy(), np.broadcast_to(qd, shape).copy()


def _check_moving_force_args(P, v, L, EI, m_per_length, damping_ratio):
    _positive(P=P, v=v, L=L, EI=EI, m_per_length=m_per_length)
    zeta = float(damping_ratio)
    if not 0.0 <= zeta < 1.0:
        raise ValueError("damping_ratio must satisfy 0 <= zeta < 1")
    return zeta


def moving_force_modal_response(t, P, v, L, EI, m_per_length, n_terms=200, damping_ratio=0.0):
    """Modal coordinates ``q_n(t)`` and velocities of the moving-force problem.

    ``w(x, t) = sum_n q_n(t) sin(n pi x / L)`` (upward positive) where, while the force is on
    the beam (``0 <= t <= L/v``),

        q_n'' + 2 zeta omega_n q_n' + omega_n^2 q_n = -(2 P / (m L)) sin(Omega_n t),
        Omega_n = n pi v / L,  omega_n = (n pi / L)^2 sqrt(EI / m),

    from rest (Frýba 1972, ch. 1; the minus sign because the force acts downward and w is
    upward). For ``t > L/v`` each mode vibrates freely from its state at ``t = L/v``; for
    ``t < 0`` the beam is at rest. Each piece is the exact closed form (undamped:
    resonance-safe form; damped: classical closed form, ``0 <= zeta < 1``).

    Returns ``(q, q_dot)``, each of shape ``(n_terms,) + np.shape(t)``.
    """
    zeta = _check_moving_force_args(P, v, L, EI, m_per_length, damping_ratio)
    return _modal_response(t, _mode_numbers(n_terms), P, v, L, EI, m_per_length, zeta)


def moving_force_deflection(x, t, P, v, L, EI, m_per_length, n_terms=200, damping_ratio=0.0):
    """Deflection w(x, t) (m, upward positive) under a constant downward force moving on a beam.

    Constant force of magnitude ``P`` (N, acting downward) entering a simply supported
    Euler-Bernoulli beam (span ``L``, stiffness ``EI``, mass ``m_per_length``) at ``x = 0``
    at ``t = 0`` and moving at constant speed ``v``; the beam is initially at rest and
    undeformed. Modal series solution of Frýba (1972), ch. 1, with each mode's exact forced +
    free response while the force is on the beam and exact free vibration from the state at
    ``t = L/v`` afterwards (see :func:`moving_force_modal_response`). The resonant case
    ``omega_n == n pi v / L`` is handled exactly. Optional modal damping ratio ``zeta`` (the
    same for every mode, viscous, ``0 <= zeta < 1``), treated in closed form.

    ``x`` and ``t`` are broadcast against each other (vectorised over t, and over x).
    The series converges like ``n**-4`` for the deflection; ``n_terms = 200`` gives ~1e-8
    relative truncation of the static part.
    """
    zeta = _check_moving_force_args(P, v, L, EI, m_per_length, damping_ratio)
    modes = _mode_numbers(n_terms)
    x = np.asarray(x, dtype=float)
    t = np.asarray(t, dtype=float)
    xb, tb = np.broadcast_arrays(x, t)
    xf, tf = xb.ravel(), tb.ravel()
    out = np.zeros(xf.shape)
    chunk = 32
    for start in range(0, modes.size, chunk):
        n = modes[start:start + chunk]
        q, _ = _modal_response(tf, n, P, v, L, EI, m_per_length, zeta)
        out += np.sum(q * np.sin(n[:, None] * np.pi * xf[None, :] / L), axis=0)
    return out.reshape(xb.shape)


# ---------------------------------------------------------------------------------------------
# 3. Sprung mass crossing a simply supported beam (Biggs 1964; Yang & Yau 1997)
# ---------------------------------------------------------------------------------------------

# The sprung-mass reference lives in ttbi_studies.sprung_mass_reference, because the paper
# reproduction's Figure 8 draws it. It stays independent of the simulator: that module imports only
# numpy and scipy (tests/test_paper_report.py checks it), like everything in this file.
from ttbi_studies.sprung_mass_reference import moving_sprung_mass_reference  # noqa: E402


# ---------------------------------------------------------------------------------------------
# 4. Stored sprung-mass references (computed once by tests/data/make_reference_solutions.py)
# ---------------------------------------------------------------------------------------------

STORED_REFERENCES = Path(__file__).resolve().parent / "data" / "sprung_mass_references.npz"
"""Sprung-mass references computed once (tests/data/make_reference_solutions.py): the 30-mode ones
of the bundled scenarios sprung_mass_biggs and sprung_mass_sinusoidal
(tests/test_verification_models.py), the Biggs beam with 20 and 40 modes and its slow-speed
limits (tests/test_reference_solutions.py), and one cheap case that tests/test_reference_solutions.py
recomputes to hold the file to this module."""

PARAMETER_KEYS = ("L", "EI", "m_per_length", "Mv", "kv", "v", "amplitude_m", "wavelength_m")
OUTPUT_KEYS = ("t", "midspan_w", "mass_y", "mass_v", "mass_acc", "contact_force")


def sprung_mass_parameters(scenario: dict) -> dict:
    """The reference's inputs from a sprung-mass scenario (a dict of a bundled sprung_mass_* file).

    L span (m), EI = E I (N m^2), m_per_length = A rho (kg/m), Mv sprung mass (kg), kv spring
    (N/m), v = speed_kmh / 3.6 (m/s); amplitude_m and wavelength_m (m) of the first rail sinusoid
    (0 and 1 for a smooth rail)."""
    v, br = scenario["vehicle"], scenario["bridge"]
    waves = (scenario.get("irregularities") or {}).get("sinusoids") or []
    wave = waves[0] if waves else {"amplitude_m": 0.0, "wavelength_m": 1.0}
    return {"L": br["length_m"], "EI": br["youngs_modulus_Pa"] * br["second_moment_m4"],
            "m_per_length": br["area_m2"] * br["density_kg_per_m3"], "Mv": v["mass_kg"],
            "kv": v["stiffness_N_per_m"], "v": v["speed_kmh"] / 3.6,
            "amplitude_m": wave["amplitude_m"], "wavelength_m": wave["wavelength_m"]}


def sprung_mass_case(parameters: dict, options: dict) -> dict:
    """moving_sprung_mass_reference of ``parameters`` (sprung_mass_parameters) with ``options``
    (its keyword arguments: n_modes, n_out or t_eval, t_end, rtol, atol); the sinusoidal rail
    profile r(x) = amplitude_m sin(2 pi x / wavelength_m) included when amplitude_m is not 0."""
    a, lam = parameters["amplitude_m"], parameters["wavelength_m"]
    profile = None
    if a != 0.0:
        def profile(x):
            return a * np.sin(2 * np.pi * np.asarray(x) / lam)
    p = dict(options)
    if "t_eval" in p:
        p["t_eval"] = np.asarray(p["t_eval"], dtype=float)
    return moving_sprung_mass_reference(parameters["L"], parameters["EI"], parameters["m_per_length"],
                                        parameters["Mv"], parameters["kv"], parameters["v"], profile=profile, **p)


def _stored() -> dict:
    if not _STORED:
        with np.load(STORED_REFERENCES) as data:
            _STORED.update({key: data[key] for key in data.files})
    return _STORED


_STORED: dict = {}


def stored_case_names() -> list:
    """The names of the cases in the stored file."""
    return sorted({key.split("/", 1)[0] for key in _stored()})


def stored_sprung_mass_reference(name: str, parameters: dict | None = None) -> dict:
    """A stored reference case: its ``parameters`` (sprung_mass_parameters, floats), ``options``
    and the outputs ``t`` (s), ``midspan_w`` (m, up), ``mass_y`` (m, up), ``mass_v`` (m/s),
    ``mass_acc`` (m/s^2, up) and ``contact_force`` (N) as moving_sprung_mass_reference returns
    them. With ``parameters`` given, they must be the ones the case was computed for (else
    ValueError: run tests/data/make_reference_solutions.py)."""
    data = _stored()
    stored = dict(zip(PARAMETER_KEYS, data[f"{name}/parameters"].tolist()))
    if parameters is not None and {k: float(parameters[k]) for k in PARAMETER_KEYS} != stored:
        raise ValueError(f"{STORED_REFERENCES.name}: case {name} was computed for {stored}, not for {parameters}; "
                         "run tests/data/make_reference_solutions.py")
    out = {"parameters": stored, "options": json.loads(str(data[f"{name}/options"]))}
    out.update({key: data[f"{name}/{key}"] for key in OUTPUT_KEYS})
    return out


def write_stored_references(path: Path, cases: dict, keep: bool = False) -> None:
    """Compute every case ``name -> (parameters, options)`` (sprung_mass_case) and write them to
    ``path``; with ``keep``, the cases already in the file that are not named are kept."""
    arrays = {}
    if keep and Path(path).is_file():
        with np.load(path) as data:
            arrays = {key: data[key] for key in data.files if key.split("/", 1)[0] not in cases}
    for name, (parameters, options) in cases.items():
        ref = sprung_mass_case(parameters, options)
        arrays[f"{name}/parameters"] = np.array([float(parameters[k]) for k in PARAMETER_KEYS])
        arrays[f"{name}/options"] = np.array(json.dumps(options))
        for key in OUTPUT_KEYS:
            arrays[f"{name}/{key}"] = ref[key]
    np.savez_compressed(path, **arrays)
