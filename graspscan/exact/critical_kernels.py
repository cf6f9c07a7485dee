r"""The friction a force-closure grasp needs, bracketed by proofs: compiled, one grasp at a time.

graspscan's force closure at friction mu (``certificate``) is rank(G*) = 6 and
t*(mu) > tau(mu) = fl(mu tol_exact.margin). It only grows with mu: forces f
with slacks mu f_n,i - ||f_t,i|| >= t > mu m (m = tol_exact.margin) have
f_n,i > m, so at mu' > mu their slacks are at least t + (mu' - mu) m > mu' m.
(G does not depend on mu, so neither does the rank condition.) The grasps
force closure at some mu therefore form an interval [mu_c, inf) or (mu_c, inf),
and ``critical_frictions`` brackets its end:

    force closure proved at hi,  not force closure proved at lo = fl(hi (1 - w)),

w the relative width (``constants.CRITICAL_FRICTION_WIDTH``), hi a float32
value (the smallest float32 at which the forces found prove force closure),
so the float32 column holds hi exactly.

The method (Dinkelbach's, for the fractional program mu_c = min over
equilibria f of max_i ||f_t,i|| / (f_n,i - m), with a secant to aim it):
forces f that prove force closure somewhere give the smallest float32 mu at
which they still do (``upper_end``: a certificate check, no solve), the first
from the run's own certificate. Then, repeatedly, the exact stage's
interior-point method (``kernels.solve_grasp``) solves the program at a
friction x below hi: the secant of t*(mu) - tau(mu) through the last two
solves that proved force closure (the run's the first) aims x a half width
above its root, so that the optimum's forces land hi within [root, root
(1 + w / 2)]; once that root is at or above lo = fl(hi (1 - w)), or with no
secant yet, x = lo.

- t_lo(x) > tau(x): the optimum's forces give a new hi = ``upper_end`` < x
  (a Dinkelbach step: their own cone-angle ratio, never below mu_c), or the
  float32 at x itself where the optimum all but unloads a contact;
- t_hi(x) <= tau(x): not force closure at x is proved; at x = lo, [lo, hi] is
  the bracket;
- neither: x once more in verdict mode (whose dual proofs do not wait for a
  positive t, as the margin mode's do: below mu_c, t* = 0 is the optimum),
  then the midpoint of x and hi.

Where the secant expects no force closure at lo, that solve runs in verdict
mode (it stops at the first proof). Each step lowers hi by at least the factor
1 - w. t*(mu) is convex near the root in practice, so the secant's root lies
above the true one and the search closes in from above. A grasp the method
cannot bracket within ``max_solves`` solves is left UNSETTLED for the numpy
path (``critical``: Clarabel, from what was proved here); one proved force
closure at or below ``constants.CRITICAL_FRICTION_FLOOR`` is not searched
further (FLOORED: its lower end is not claimed).
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled.marks import kernel
from .certificate_kernels import primal_lower_bound
from .kernels import chunk_workspace, grasp_set_up, solve_grasp

#: ``critical_frictions``' status codes (FLOORED: force closure proved at a friction at or below the floor).
BRACKETED, UNSETTLED, FLOORED = 1, 2, 3

#: float32 steps an ``upper_end`` climbs above its estimate before it gives up
#: (the estimate is rounded up by far more than the certificate's rounding terms).
_UPPER_STEPS = 8


@kernel
def float32_at_least(x) -> float:
    """The smallest float32 value >= x (as a float64)."""
    v = np.float32(x)
    if np.float64(v) < x:
        v = np.nextafter(v, np.float32(np.inf))
    return np.float64(v)


@kernel
def upper_end(g, eps_g, frobenius, sigma_lo, f, margin, limit) -> float:
    """The smallest float32 mu <= ``limit`` at which the forces f (12,) prove force closure (inf if none is found).

    The float slacks give mu > ||f_t,i|| / (f_n,i - margin) for each i; the
    rigorous check (``primal_lower_bound`` > fl(mu margin)) at that value
    rounded up to float32, else up to ``_UPPER_STEPS`` float32 steps above.
    """
    top = max(max(f[0], f[3]), max(f[6], f[9]))
    if not top > 0.0:
        return np.inf
    estimate = 0.0
    for i in range(4):
        normal = f[3 * i] / top if top > 1.0 else f[3 * i]
        tangent = math.sqrt(f[3 * i + 1] * f[3 * i + 1] + f[3 * i + 2] * f[3 * i + 2])
        if top > 1.0:
            tangent = tangent / top
        if not normal > margin:
            return np.inf
        estimate = max(estimate, tangent / (normal - margin))
    return proved_from(g, eps_g, frobenius, sigma_lo, f, margin, float32_at_least(estimate * (1.0 + 1e-12)), limit)


@kernel
def proved_from(g, eps_g, frobenius, sigma_lo, f, margin, mu, limit) -> float:
    """The first of the float32 values mu, mu + 1 step, ... (``_UPPER_STEPS`` of them, none above ``limit``)
    at which the forces f prove force closure; inf if none."""
    for _ in range(_UPPER_STEPS):
        if not mu <= limit:
            return np.inf
        if primal_lower_bound(g, eps_g, frobenius, sigma_lo, f, mu) > mu * margin:
            return mu
        mu = float32_at_least(mu * (1.0 + 2.0**-24))
    return np.inf


@kernel
def critical_frictions(
    points, normals, mu, run_forces, run_t, margin, rank, margin_gap, condition_guard, max_iterations, step_fraction,
    factor, floor, max_solves, hi_out, lo_out, status, solves,
) -> None:
    """Bracket the critical friction of a chunk of force-closure grasps (module docstring).

    Parameters
    ----------
    points, normals : (K, 4, 3) float64
        Positions and unit inward normals of grasps proved force closure at ``mu``.
    mu : float
        The run's friction.
    run_forces : (K, 12) float64
        Their certificates at ``mu`` (NaN rows: start from ``mu`` itself).
    run_t : (K,) float64
        Their proved t_lo at ``mu`` (the secant's first point).
    margin, rank, margin_gap, condition_guard : float
        tol_exact.margin, .rank, .margin_gap, .proposer_condition.
    max_iterations : int; step_fraction : float
        ``kernels.solve_grasp``'s.
    factor : float
        fl(1 - w), w the bracket's relative width.
    floor : float
        A grasp proved force closure at a friction at or below this is FLOORED there.
    max_solves : int
        Interior-point solves per grasp before it is left UNSETTLED.
    hi_out : (K,) float64, out
        The float32 value at which force closure is proved (BRACKETED and FLOORED rows;
        UNSETTLED ones: the lowest proved, or NaN where the grasp was not tried).
    lo_out : (K,) float64, out
        fl(hi_out factor), at which not force closure is proved (UNSETTLED rows: the
        largest friction proved not force closure, 0 if none).
    status : (K,) int8, out
        BRACKETED or UNSETTLED.
    solves : (K,) int64, out
        Interior-point solves spent.
    """
    lengths = (run_t.shape[0], hi_out.shape[0], lo_out.shape[0], status.shape[0], solves.shape[0])
    setup, solving = chunk_workspace(points, normals, run_forces, lengths)
    g, errors, block_norms, null, r = setup[2], setup[3], setup[4], setup[11], setup[12]
    best = solving[8]
    for k in range(points.shape[0]):
        status[k] = UNSETTLED
        hi_out[k], lo_out[k] = np.nan, np.nan
        solves[k] = 0
        proved, eps_g, frobenius, sigma_lo = grasp_set_up(points[k], normals[k], condition_guard, rank, setup)
        if not proved:
            continue
        hi = upper_end(g, eps_g, frobenius, sigma_lo, run_forces[k], margin, np.inf)
        if not hi < np.inf:
            hi = float32_at_least(mu)  # force closure at mu, hence at anything above it
        lo = 0.0  # the largest friction proved not force closure
        # The last two solves that proved force closure, (x, t_lo(x) - x margin), for the secant.
        a_x, a_phi, b_x, b_phi = mu, run_t[k] - mu * margin, np.nan, np.nan
        undecided_at = -1.0
        retry_at, retried = -1.0, False
        expect_not = False
        spent = 0
        while spent < max_solves:
            if hi <= floor:
                hi_out[k] = hi
                status[k] = FLOORED
                break
            final_lo = hi * factor
            if retry_at >= 0.0:  # the same lower end once more, in verdict mode
                x, expect_not = retry_at, True
            elif undecided_at >= 0.0:
                x = 0.5 * (undecided_at + hi)
            elif final_lo <= lo or not b_x == b_x:
                x = final_lo
                expect_not = final_lo <= lo
            else:
                # The secant's root, aimed w / 2 above: its optimum's ratio then lands in
                # [root, root (1 + w / 2)] and the next lower end below the root.
                slope = (a_phi - b_phi) / (a_x - b_x)
                x = (b_x - b_phi / slope) * (1.0 + 0.5 * (1.0 - factor)) if slope > 0.0 else final_lo
                if not x < final_lo:
                    x = final_lo
                    expect_not = slope > 0.0
                elif not x > lo:
                    x = 0.5 * (lo + final_lo)
            undecided_at, retry_at = -1.0, -1.0
            tau = x * margin
            # Where not force closure is expected, a verdict is enough (it stops at the first proof);
            # elsewhere the optimum's forces make the next step.
            t_lo, t_hi, _ = solve_grasp(
                g, null, r, errors, block_norms, eps_g, frobenius, sigma_lo, x, tau, margin_gap,
                max_iterations, step_fraction, not expect_not, solving,
            )
            expect_not = False
            spent += 1
            closure, not_closure = t_lo > tau, t_hi <= tau
            if closure and not_closure:  # a wrong proof: leave it to the next solver
                break
            if closure:
                new = upper_end(g, eps_g, frobenius, sigma_lo, best, margin, hi)
                if not new < hi:  # an optimum that nearly unloads a contact: its proof at x still holds above x
                    new = proved_from(g, eps_g, frobenius, sigma_lo, best, margin, float32_at_least(x), hi)
                if not new < hi:
                    break
                hi = new
                if b_x == b_x:
                    a_x, a_phi = b_x, b_phi
                b_x, b_phi = x, t_lo - tau
            elif not_closure:
                if x == final_lo:
                    hi_out[k], lo_out[k] = hi, final_lo
                    status[k] = BRACKETED
                    break
                lo = max(lo, x)
            elif x == final_lo and not retried:
                retry_at, retried = x, True
            elif x == final_lo:
                undecided_at = x
            else:
                break
        solves[k] = spent
        if status[k] == UNSETTLED:  # what was proved, for the next solver to start from
            hi_out[k], lo_out[k] = hi, lo
