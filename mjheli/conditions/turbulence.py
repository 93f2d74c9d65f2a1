"""Dryden atmospheric turbulence: the low-altitude model of MIL-F-8785C, as seeded gust series.

Below 1000 ft the specification sets the turbulence from the height h above the ground and the
mean wind W20 measured at 20 ft (6.096 m): 15, 30 or 45 kt for light, moderate or severe
turbulence (`SEVERITY_W20`). With h in feet inside the formulas (MIL-F-8785C section 3.7 and
MIL-HDBK-1797, low-altitude scale lengths and intensities; in SI the lengths come out in metres
when h is, since only the factor f = 0.177 + 0.000823 h_ft needs feet):

    sigma_w = 0.1 W20,    sigma_u = sigma_v = sigma_w / f^0.4                          (1)
    L_w = h,              L_u = L_v = h / f^1.2                                          (2)

At 1000 ft, f = 1 and the three components meet the isotropic medium-altitude model. One form is
used throughout, MIL-F-8785C's, with these L_v and L_w in (4) and (5); MIL-HDBK-1797 gives L_v and
L_w as half of these and writes 2 L_v, 2 L_w in its filters, the same spectra.

The field is frozen and carried past the aircraft at the mean airspeed V, so a spatial frequency
Omega is seen at omega = V Omega; this holds while the gusts are small beside V, which a hover in a
light wind strains. The filters are MIL-F-8785C's Dryden forms (its table of
spectra, written as forming filters on MathWorks' "Dryden Wind Turbulence Model (Continuous)"
page), with b the aircraft's span and s the Laplace variable:

    H_u(s) = sigma_u sqrt(2 L_u / V) / (1 + (L_u/V) s)                                   (3)
    H_v(s) = sigma_v sqrt(L_v / V) (1 + sqrt(3) (L_v/V) s) / (1 + (L_v/V) s)^2, w alike   (4)
    H_p(s) = sigma_w sqrt(0.8 pi / V) (pi / (4 b))^(1/6) / (L_w^(1/3) (1 + (4 b/(pi V)) s)) (5)
    H_q(s) = +(s/V) / (1 + (4 b/(pi V)) s) H_w(s)                                         (6)
    H_r(s) = -(s/V) / (1 + (3 b/(pi V)) s) H_v(s)                                         (7)

The handbooks write each filter for a white noise whose one-sided spectrum is 1 per rad/s (a
two-sided intensity of pi); (3)-(7) are theirs times sqrt(pi), for white noise of unit intensity,
E[n(t) n(t + tau)] = delta(tau). So a gust's variance is (1/2 pi) times the integral of |H(j omega)|^2
over all omega, which is sigma^2 for (3) and (4), and its one-sided spectrum is 2 |H(j 2 pi f)|^2 per
Hz. Four independent noises drive u, v, w and p; q_g and r_g are filtered w_g and v_g, on their
noises. The integral scale (V times the integral of the autocorrelation) of u is L_u; the
autocorrelation of (4) is sigma^2 (1 - x/(2 L)) exp(-x/L) at separation x, whose integral scale is L/2.

Axes: x along the mean wind (the way the air moves past the aircraft), horizontal; y to its right;
z down. (u_g, v_g, w_g) is the air's gust velocity and (p_g, q_g, r_g) the rigid rotation its
gradients amount to, p_g = dw_g/dy, q_g = -dw_g/dx, r_g = dv_g/dx; the aircraft's velocity and rates
relative to the air are its own minus these, once rotated into its axes. As the field moves along
+x at V, d/dx = -(1/V) d/dt, which gives (6) and (7) the signs of MIL-F-8785C's forms. The handbooks
print other sign pairs (MIL-HDBK-1797B's -q, +r is this rotation with x into the relative wind, as
in flight axes), so mix their rates with these only after matching the convention.

Each filter is a chain of first-order lags (every pole is real), so x' = A x + B n has a
lower-triangular A. It is discretised exactly as a stochastic system: Phi = exp(A dt), the
increment's covariance Q_d = integral over [0, dt] of exp(A t) B B' exp(A' t) by Van Loan's method
(C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE Trans. Automatic
Control 23(3), 1978), x_{k+1} = Phi x_k + Q_d^(1/2) n_k; x_0 is drawn from the stationary covariance
(P = Phi P Phi' + Q_d), so a series has no start-up transient and its statistics do not depend on dt.

References: MIL-F-8785C, Flying Qualities of Piloted Airplanes, U.S. Department of Defense, 1980,
section 3.7; MIL-HDBK-1797, Flying Qualities of Piloted Aircraft, 1997. (1)-(2) agree with JSBSim's
FGWinds, (3)-(7) with the MathWorks page above.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import linalg

from mjheli.errors import InputError

KNOT = 1852.0 / 3600.0  # m/s
FOOT = 0.3048  # m
MAX_HEIGHT = 1000.0 * FOOT  # m, where the low-altitude model ends
SEVERITY_W20: dict[str, float] = {"light": 15.0 * KNOT, "moderate": 30.0 * KNOT, "severe": 45.0 * KNOT}  # m/s
GUST_NAMES = ("u_g", "v_g", "w_g", "p_g", "q_g", "r_g")  # the columns of `Dryden.series`
# The noise (u, v, w, p) that drives each gust: q_g filters w_g (6) and r_g filters v_g (7).
_NOISE_OF = (0, 1, 2, 3, 2, 1)


def w20_of(severity: str) -> float:
    """The wind at 20 ft [m/s] that sets a severity's intensity (`SEVERITY_W20`)."""
    try:
        return SEVERITY_W20[severity]
    except (KeyError, TypeError):
        raise InputError(f"unknown turbulence severity {severity!r}: choose one of {', '.join(SEVERITY_W20)}") from None


def _lag_pair(a: float, a_rate: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Filter (4) for sigma = 1 and its rate filter's lag, as states x1 = n/(s + a), x2 = a x1/(s + a)
    and x3 = a_rate y/(s + a_rate). Returns the lower-triangular A, the row of y = c1 x1 + c2 x2 and the
    row of s y/(s + a_rate) = y - x3."""
    # c1/(s + a) + c2 a/(s + a)^2 = sqrt(a) (sqrt(3) s + a)/(s + a)^2, which is (4) with a = V/L.
    c1, c2 = math.sqrt(3.0 * a), (1.0 - math.sqrt(3.0)) * math.sqrt(a)
    A = np.array([[-a, 0.0, 0.0], [a, -a, 0.0], [a_rate * c1, a_rate * c2, -a_rate]])
    y = np.array([c1, c2, 0.0])
    return A, y, y - np.array([0.0, 0.0, 1.0])


def _sqrt_psd(m: np.ndarray) -> np.ndarray:
    """The symmetric square root of a covariance. Q_d of a chain of lags is nearly singular for small
    dt (its eigenvalues go as dt, dt^3, dt^5) and singular where a filter's zero cancels a lag, so a
    Cholesky factor can fail where this cannot; round-off negatives are clipped."""
    values, vectors = np.linalg.eigh(m)
    return (vectors * np.sqrt(np.clip(values, 0.0, None))) @ vectors.T


@dataclasses.dataclass(frozen=True)
class Dryden:
    """Low-altitude Dryden turbulence at one height, airspeed and wind; validated on construction.

    `height` [m] above the ground, in (0, 304.8]; `airspeed` [m/s] > 0, the mean speed of the air
    past the aircraft; `w20` [m/s] >= 0, the wind at 20 ft (`w20_of`); `span` [m] > 0, the span b of
    the rotational gusts (for a helicopter, e.g. its rotor diameter).
    """

    height: float
    airspeed: float
    w20: float
    span: float

    def __post_init__(self) -> None:
        for name in ("height", "airspeed", "w20", "span"):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise InputError(f"Dryden {name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise InputError(f"Dryden {name} must be finite, got {float(value)}")
            object.__setattr__(self, name, float(value))
        if self.height <= 0.0:
            raise InputError(f"Dryden height = {self.height:g} m: the height above the ground must be positive")
        if self.height > MAX_HEIGHT:
            raise InputError(f"Dryden height = {self.height:g} m is above {MAX_HEIGHT:g} m (1000 ft), where MIL-F-8785C's "
                             "low-altitude model ends; its medium/high-altitude model is not implemented")
        if self.airspeed <= 0.0:
            raise InputError(f"Dryden airspeed = {self.airspeed:g} m/s: the frozen field is carried past the aircraft at this "
                             "speed, so it must be positive (in still air there is no Dryden turbulence)")
        if self.w20 < 0.0:
            raise InputError(f"Dryden w20 = {self.w20:g} m/s: the wind at 20 ft must not be negative (0: no turbulence)")
        if self.span <= 0.0:
            raise InputError(f"Dryden span = {self.span:g} m: the span of the rotational gusts must be positive")

    @property
    def _f(self) -> float:
        return 0.177 + 0.000823 * (self.height / FOOT)  # the factor of (1)-(2), h in feet

    @property
    def sigma_w(self) -> float:
        """m/s, (1)."""
        return 0.1 * self.w20

    @property
    def sigma_u(self) -> float:
        """m/s, (1)."""
        return self.sigma_w / self._f**0.4

    @property
    def sigma_v(self) -> float:
        """m/s, (1)."""
        return self.sigma_u

    @property
    def L_w(self) -> float:
        """m, (2)."""
        return self.height

    @property
    def L_u(self) -> float:
        """m, (2)."""
        return self.height / self._f**1.2

    @property
    def L_v(self) -> float:
        """m, (2): MIL-F-8785C's L_v = L_u. MIL-HDBK-1797 halves L_v and L_w but doubles them again inside
        its v and w filters, the same spectra; its halved lengths in (4) would halve the v and w scales."""
        return self.L_u

    def _realisation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C) of the eight-state filter bank x' = A x + B n, gusts = C x, for the noises n of
        (u, v, w, p). States: u's lag; v's lag pair and r's lag; w's lag pair and q's lag; p's lag."""
        V, b = self.airspeed, self.span
        a_u, a_q, a_r = V / self.L_u, math.pi * V / (4.0 * b), math.pi * V / (3.0 * b)
        A_v, v_row, v_rate = _lag_pair(V / self.L_v, a_r)
        A_w, w_row, w_rate = _lag_pair(V / self.L_w, a_q)
        A = linalg.block_diag(-a_u, A_v, A_w, -a_q)
        B = np.zeros((8, 4))
        B[[0, 1, 4, 7], [0, 1, 2, 3]] = 1.0
        gain_p = self.sigma_w * math.sqrt(0.8 * math.pi / V) * (math.pi / (4.0 * b)) ** (1.0 / 6.0) / self.L_w ** (1.0 / 3.0)
        C = np.zeros((6, 8))
        C[0, 0] = self.sigma_u * math.sqrt(2.0 * a_u)  # (3) as sigma_u sqrt(2 a_u)/(s + a_u)
        C[1, 1:4] = self.sigma_v * v_row
        C[2, 4:7] = self.sigma_w * w_row
        C[3, 7] = gain_p * a_q  # (5) as gain a_q/(s + a_q)
        C[4, 4:7] = self.sigma_w * a_q / V * w_rate  # (6): (s/V)/(1 + s/a_q) = (a_q/V) s/(s + a_q)
        C[5, 1:4] = -self.sigma_v * a_r / V * v_rate  # (7)
        return A, B, C

    def frequency_response(self, omega) -> np.ndarray:
        """(len(omega), 6) complex: each gust's response H(j omega) to the unit-intensity noise that
        drives it, (3)-(7), at angular frequencies omega [rad/s]."""
        A, B, C = self._realisation()
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        response = C @ np.linalg.solve(1j * omega[:, None, None] * np.eye(len(A)) - A, B)
        return response[:, range(6), _NOISE_OF]

    @property
    def covariance(self) -> np.ndarray:
        """(6, 6) stationary covariance of (u_g, v_g, w_g [m/s], p_g, q_g, r_g [rad/s]): its diagonal is
        sigma_u^2, sigma_v^2, sigma_w^2 and the rotational gusts' variances."""
        A, B, C = self._realisation()
        return C @ linalg.solve_continuous_lyapunov(A, -B @ B.T) @ C.T

    def series(self, n: int, dt: float, seed: int) -> np.ndarray:
        """(n, 6) gusts u_g, v_g, w_g [m/s] and p_g, q_g, r_g [rad/s], sampled every dt s, in the mean-wind
        axes (x along the mean wind, horizontal; y to its right; z down), from np.random.default_rng(seed)."""
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InputError(f"series n = {n!r}: the number of samples must be a whole number >= 1")
        if isinstance(dt, (bool, np.bool_)) or not isinstance(dt, (int, float, np.integer, np.floating)) \
                or not math.isfinite(dt) or dt <= 0.0:
            raise InputError(f"series dt = {dt!r}: the sample interval must be a positive, finite number of seconds")
        from scipy import signal  # 0.4 s of import: paid by flights in turbulence, not by every command

        A, B, C = self._realisation()
        k = len(A)
        # Van Loan: exp([[-A, B B'], [0, A']] dt) = [[., Phi^-1 Q_d], [0, Phi']].
        van_loan = linalg.expm(np.block([[-A, B @ B.T], [np.zeros((k, k)), A.T]]) * dt)
        phi = van_loan[k:, k:].T
        q_d = phi @ van_loan[:k, k:]
        rng = np.random.default_rng(seed)
        x = np.empty((n, k))
        x[0] = _sqrt_psd(linalg.solve_discrete_lyapunov(phi, q_d)) @ rng.standard_normal(k)
        increments = rng.standard_normal((n - 1, k)) @ _sqrt_psd(q_d).T
        # Phi = exp(A dt) is lower-triangular like A, so state i is a first-order recursion driven by its
        # increment and the states before it: lfilter runs each without a Python loop over the samples.
        for i in range(k):
            forcing = increments[:, i] + x[:-1, :i] @ phi[i, :i]
            x[:, i] = signal.lfilter([1.0], [1.0, -phi[i, i]], np.concatenate(([x[0, i]], forcing)))
        return x @ C.T
