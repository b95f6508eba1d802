"""Published bedload relations to validate against (REFERENCES.md).

Conventions: ``R = rho_s / rho - 1``, ``tau* = tau_b / (rho R g D)``,
``q* = q / sqrt(R g D**3)``, ``D* = D (R g / nu**2)**(1/3)``,
``Re_p = sqrt(R g D) D / nu``.  Every law takes arrays and returns 0 below
its threshold.

Examples
--------
>>> round(float(meyer_peter_muller(0.1)), 4)
0.0976
>>> round(float(wong_parker(0.1)), 4)
0.0451
>>> round(float(soulsby_whitehouse(particle_diameter_number(0.005))), 4)
0.0526
"""

import numpy as np


def _excess(tau, tau_c):
    return np.maximum(np.asarray(tau, dtype=float) - tau_c, 0.0)


def meyer_peter_muller(tau):
    """Meyer-Peter & Mueller (1948): ``q* = 8 (tau* - 0.047)**1.5``."""
    return 8.0 * _excess(tau, 0.047) ** 1.5


def wong_parker(tau, variant="1.5"):
    """Wong & Parker (2006): ``3.97 (tau* - 0.0495)**1.5``, or ``4.93 (tau* - 0.047)**1.6`` (``variant="1.6"``)."""
    if variant == "1.5":
        return 3.97 * _excess(tau, 0.0495) ** 1.5
    if variant == "1.6":
        return 4.93 * _excess(tau, 0.047) ** 1.6
    raise ValueError(f"variant must be '1.5' or '1.6', got {variant!r}")


def fernandez_luque_van_beek(tau, tau_c=0.045):
    """Fernandez Luque & van Beek (1976): ``q* = 5.7 (tau* - tau*c)**1.5``."""
    return 5.7 * _excess(tau, tau_c) ** 1.5


def nielsen(tau, tau_c=0.045):
    """Nielsen (1992): ``q* = 12 tau*^0.5 (tau* - tau*c)``."""
    tau = np.asarray(tau, dtype=float)
    return 12.0 * np.sqrt(tau) * _excess(tau, tau_c)


def wilson(tau):
    """Wilson (1966), high stage: ``q* = 12 tau*^1.5``."""
    return 12.0 * np.asarray(tau, dtype=float) ** 1.5


def einstein_brown(tau):
    """Einstein-Brown: ``2.15 exp(-0.391 / tau*)`` up to 0.182, ``40 tau*^3`` above."""
    tau = np.asarray(tau, dtype=float)
    with np.errstate(divide="ignore"):
        low = 2.15 * np.exp(-0.391 / tau)
    return np.where(tau <= 0.182, low, 40.0 * tau**3)


def particle_reynolds_number(d, rho_s=2650.0, rho=1000.0, g=9.81, nu=1.0e-6):
    """``Re_p = sqrt(R g D) D / nu``."""
    r = rho_s / rho - 1.0
    return np.sqrt(r * g * np.asarray(d, dtype=float)) * d / nu


def particle_diameter_number(d, rho_s=2650.0, rho=1000.0, g=9.81, nu=1.0e-6):
    """``D* = D (R g / nu**2)**(1/3)``."""
    r = rho_s / rho - 1.0
    return np.asarray(d, dtype=float) * (r * g / nu**2) ** (1.0 / 3.0)


def brownlie(re_p):
    """Brownlie (1981): ``tau*c = 0.22 Re_p^-0.6 + 0.06 10^(-7.7 Re_p^-0.6)``."""
    x = np.asarray(re_p, dtype=float) ** -0.6
    return 0.22 * x + 0.06 * 10.0 ** (-7.7 * x)


def parker_critical_shields(re_p):
    """Parker et al. (2003): half of Brownlie's curve (0.03 fully rough)."""
    return 0.5 * brownlie(re_p)


def soulsby_whitehouse(d_star):
    """Soulsby & Whitehouse (1997): ``0.30 / (1 + 1.2 D*) + 0.055 (1 - exp(-0.020 D*))``."""
    d_star = np.asarray(d_star, dtype=float)
    return 0.30 / (1.0 + 1.2 * d_star) + 0.055 * (1.0 - np.exp(-0.020 * d_star))


def fernandez_luque_velocity(u_star, u_star_c):
    """Fernandez Luque & van Beek (1976) grain velocity ``U_p = 11.5 (u* - 0.7 u*c)`` (m/s), 0 below."""
    return 11.5 * np.maximum(np.asarray(u_star, dtype=float) - 0.7 * u_star_c, 0.0)


#: The laws of the validation band, by name.
TRANSPORT_LAWS = {"Meyer-Peter-Muller": meyer_peter_muller, "Wong-Parker": wong_parker,
                  "Fernandez Luque-van Beek": fernandez_luque_van_beek, "Nielsen": nielsen, "Wilson": wilson,
                  "Einstein-Brown": einstein_brown}


def validation_band(tau, widen=1.5):
    """Lower and upper q* of the band from Wong-Parker / ``widen`` to Meyer-Peter-Muller * ``widen``."""
    return wong_parker(tau) / widen, meyer_peter_muller(tau) * widen
