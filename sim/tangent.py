"""The section-map exponent of decision 11 from a tangent vector carried by the compiled solver.

The twin-trajectory estimate (:func:`sim.labels.section_map_lyapunov`) integrates two extra runs at rtol 1e-10;
here the variational equation rides on the labelling run itself (:class:`sim.integrate.Tangent`): the tangent
v goes through the trajectory's own Dormand–Prince stages, J v by a forward difference of the right-hand side,
and at each crossing of the section (sun mesh phase Z_s θ_s = 2πk) it is moved along the flow onto the section,
measured and renormalised in the same angle-free scaled state as the twins (every component but θ_s over
:func:`sim.simulate.state_scales`) — the tangent of the twin method's "each twin sampled at its own crossing".

No saltation term. The backlash dead zone f(d, b) is continuous in d (zero inside the clearance, d ∓ b outside),
so the mesh force k f + c ḋ and with it the vector field are continuous across the contact surfaces |d| = b;
only their Jacobian jumps. The saltation matrix I + (f⁺ − f⁻) nᵀ / (n · f⁻) of a crossing is then the
identity: the tangent passes the kink unchanged and the forward difference only sees which side each stage
lies on. One small term is left out knowingly: tooth friction is applied only while the teeth touch (f ≠ 0), on
the load |k f + c ḋ|, which at the kink is the damping force c |ḋ| — a jump of μ c |ḋ| in the friction torque,
of relative size ~ 2 μ ζ against the mesh force (1e-3 at μ = 0.05, ζ = 0.01; 2e-2 at ζ = 0.18). Its saltation
term is of that size; the comparison with the twin method (docs/tangent-exponent.md) checks that it does not
matter.
"""

from __future__ import annotations

import numpy as np

from sim.integrate import Tangent, solve
from sim.regimes import LyapunovEstimate, lyapunov_from_log_stretch
from sim.simulate import Model, integrate_gear, state_scales, tolerances

#: Forward-difference step of J v in the scaled state: ~1e-7 of each component's scale keeps the truncation
#: error (the curvature over that step) and the rounding error (1e-16 of the values over the step) both ~1e-8.
FD_STEP = 1e-7
#: Share of the returns asked for that the tangent first runs unmeasured, turning into the most expanding
#: direction (a labelling record holds ~15 % more returns than section points, so this fits in it). Measured on
#: the stable period-2 point (ζ 0.15, wear 15 µm, 1000 returns) without it: −0.0081 over all returns against
#: −0.0050 over the last half, "not converged" — the decay of the random start's faster directions.
ALIGN_SHARE = 0.05


def _weights(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """(norm weights, forward-difference weights): 1 / scale, the norm's without the cyclic sun angle."""
    fd_weights = 1.0 / state_scales(model)
    weights = fd_weights.copy()
    weights[model.index.theta_sun] = 0.0
    return weights, fd_weights


def _direction(model: Model, weights: np.ndarray, seed: int) -> np.ndarray:
    """A seeded random unit tangent (in the weighted norm) with no sun-angle part: it lies in the section."""
    keep = weights > 0
    v = np.zeros(model.y0.size)
    v[keep] = np.random.default_rng(seed).standard_normal(keep.sum()) / weights[keep]
    return v / np.linalg.norm(v * weights)


def record_tangent(model: Model, returns: int, *, from_s: float, seed: int = 0) -> Tangent:
    """A tangent for a labelling run: it starts at the first section crossing after ``from_s`` (the end of the
    transient), aligns over ``ALIGN_SHARE`` of ``returns`` and stops after ``returns`` log stretches."""
    weights, fd_weights = _weights(model)
    return Tangent(_direction(model, weights, seed), weights, fd_weights, returns, from_s=from_s, active=False,
                   fd_step=FD_STEP, align=int(ALIGN_SHARE * returns))


def exponent(log_stretch: np.ndarray) -> LyapunovEstimate:
    """The exponent per mesh cycle (per return) and its convergence, as for the twins."""
    return lyapunov_from_log_stretch(log_stretch, 1.0, unit="return")


def next_return(model: Model, y: np.ndarray, *, rtol: float = 1e-10, max_step_per_mesh: float = 40.0,
                fixed_steps_per_mesh: int = 0) -> np.ndarray:
    """The section map: from a state on the section, the state at its next crossing (the twins' step); with
    ``fixed_steps_per_mesh`` > 0 at that fixed step instead of under error control."""
    r, a = tolerances(model, rtol)
    h_max = model.mesh_period_s / max_step_per_mesh
    fixed = model.mesh_period_s / fixed_steps_per_mesh if fixed_steps_per_mesh > 0 else 0.0
    traj = solve(integrate_gear, y, 0.0, 10.0 * model.mesh_period_s, model.system, rtol=r, atol=a, h_max=h_max,
                 sample_dt=None, section_from=0.25 * model.mesh_period_s, section_capacity=1, stop_when_full=True,
                 first_step=h_max / 4, fixed_step=fixed)
    if not traj.ok:
        raise FloatingPointError(f"the solver failed on a return of the section map ({traj.message})")
    return traj.y_end


def section_map_multipliers(model: Model, y_section: np.ndarray, period: int, *, steps_per_mesh: int = 800,
                            newton_steps: int = 8, fd_step: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """The exact answer the exponent estimates converge to on a period-``period`` orbit: (the Floquet multipliers
    of the ``period``-return map, largest modulus first; the orbit's section state).

    Newton's method on P^n(z) = z in the angle-free scaled state z, from ``y_section`` near the orbit, with the
    Jacobian by central differences of step ``fd_step``. The map is integrated at a fixed step
    (``steps_per_mesh`` a mesh cycle): under error control the step sequence itself changes with the
    perturbation, and that noise over ``fd_step`` moved λ₁ by 1e-3 between steps of 1e-5 and 1e-6. At the
    period-2 test point λ₁ reads −0.007662 / −0.007665 at steps 1e-6 / 1e-7, within 3e-5 at 400, 800 and 1600
    steps a mesh cycle (1e-5 straddles the dead zone's kinks: −0.0067). The leading exponent per mesh cycle is
    then ln|μ₁| / n. Why it is needed: a slowly contracting orbit with complex pairs of nearly equal modulus (the
    period-2 test point: |μ| 0.9848 and 0.9779) turns an estimate's vector towards the leading direction only
    over hundreds of returns, so two estimates can differ without either being wrong; this is what both should
    approach."""
    ix = model.index
    scale = state_scales(model)
    keep = np.ones(y_section.size, dtype=bool)
    keep[ix.theta_sun] = False

    def power(z: np.ndarray, theta: float) -> np.ndarray:
        y = np.empty(keep.size)
        y[keep], y[ix.theta_sun] = z * scale[keep], theta
        for _ in range(period):
            y = next_return(model, y, fixed_steps_per_mesh=steps_per_mesh)
        return y

    y = y_section.copy()
    for _ in range(newton_steps):
        z, theta = y[keep] / scale[keep], y[ix.theta_sun]
        image = power(z, theta)[keep] / scale[keep]
        jac = np.empty((z.size, z.size))
        for j in range(z.size):
            dz = np.zeros(z.size)
            dz[j] = fd_step
            jac[:, j] = (power(z + dz, theta)[keep] - power(z - dz, theta)[keep]) / scale[keep] / (2 * fd_step)
        residual = image - z
        if np.linalg.norm(residual) < 1e-9 * max(1.0, np.linalg.norm(z)):
            break
        y[keep] = (z + np.linalg.solve(jac - np.eye(z.size), -residual)) * scale[keep]
    mu = np.linalg.eigvals(jac)
    return mu[np.argsort(-np.abs(mu))], y


def section_map_lyapunov_tangent(model: Model, y_section: np.ndarray, n_returns: int, *, rtol: float = 1e-8,
                                 max_step_per_mesh: float = 40.0, seed: int = 0) -> LyapunovEstimate:
    """Largest exponent of the return map, per mesh cycle, from a state on the section: the tangent counterpart
    of :func:`sim.labels.section_map_lyapunov` (same start, ``n_returns`` measured returns after the alignment
    ones; one run instead of two)."""
    weights, fd_weights = _weights(model)
    skip = 0.25 * model.mesh_period_s  # a start on the section is not a return
    tangent = Tangent(_direction(model, weights, seed), weights, fd_weights, n_returns, from_s=skip, active=True,
                      fd_step=FD_STEP, align=int(ALIGN_SHARE * n_returns))
    r, a = tolerances(model, rtol)
    h_max = model.mesh_period_s / max_step_per_mesh
    returns = n_returns + tangent.align
    traj = solve(integrate_gear, y_section, 0.0, 1.5 * (returns + 2) * model.mesh_period_s, model.system, rtol=r,
                 atol=a, h_max=h_max, sample_dt=None, section_from=skip, section_capacity=returns,
                 stop_when_full=True, first_step=h_max / 4, tangent=tangent)
    if not traj.ok or traj.tangent_log_stretch.size < n_returns:
        raise FloatingPointError(f"the tangent run gave {traj.tangent_log_stretch.size} of {n_returns} returns "
                                 f"({traj.message})")
    return exponent(traj.tangent_log_stretch)
