#!/usr/bin/env python3
"""Contact time and restitution of granrot's WCA contact against the decks' Hooke spring.

A head-on collision of two d = 1 spheres (reduced mass 1/2) with normal damping
gamma_n = 5 is integrated through granrot's repulsion f = 48/r [(1/r)^12 - (1/r)^6 / 2],
which acts from r = 2^(1/6) inwards; the linear spring's values are closed-form. This is
where the README's numbers for choosing kn come from.
"""

import math

MU, GAMMA, R_CUT = 0.5, 5.0, 2 ** (1 / 6)


def wca(r):
    return 48 / r * (r**-12 - 0.5 * r**-6)


def wca_slope(r):
    return -(-624 * r**-14 + 168 * r**-8)


def wca_collision(v, dt=2e-6):
    """Contact time, restitution and closest approach for approach speed v."""
    r, rd, t, rmin = R_CUT, -v, 0.0, R_CUT
    while True:
        rd += (wca(r) - GAMMA * rd) / MU * dt
        r += rd * dt
        t += dt
        rmin = min(rmin, r)
        if r >= R_CUT:
            return t, rd / v, rmin


def hooke(k):
    """Contact time and restitution of a damped linear spring (both independent of v)."""
    beta = GAMMA / (2 * MU)
    tc = math.pi / math.sqrt(k / MU - beta**2)
    return tc, math.exp(-beta * tc)


def hooke_k_for(tc):
    beta = GAMMA / (2 * MU)
    return MU * ((math.pi / tc) ** 2 + beta**2)


def main():
    print("WCA slope -df/dr: at r = d %.0f, at the cutoff %.0f" % (wca_slope(1.0), wca_slope(R_CUT)))
    for load in (5, 10, 20, 40):
        lo, hi = 0.8, R_CUT
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if wca(mid) > load else (lo, mid)
        print(f"  static load {load:>2}: r = {lo:.3f} d, slope {wca_slope(lo):.0f}")
    print("impact speed  WCA t_c  WCA e  r_min/d  Hooke kn with that t_c")
    for v in (0.25, 0.5, 1.0, 2.0, 4.0):
        tc, e, rmin = wca_collision(v)
        print(f"{v:>12}  {tc:7.3f}  {e:5.2f}  {rmin:7.3f}  {hooke_k_for(tc):8.0f}")
    for k in (100, 432):
        tc, e = hooke(k)
        print(f"Hooke kn = {k}: t_c = {tc:.3f}, e = {e:.2f} (any speed)")


if __name__ == "__main__":
    main()
