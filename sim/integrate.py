"""Compiled Dormand–Prince 5(4) with error control, dense output, fixed-rate sampling and section events.

The solver knows nothing of gears: :func:`make_dopri5` specialises it, at import time of the caller's module,
to one right-hand side ``rhs(t, y, p, dydt)`` (writes dy/dt into ``dydt``) and one section coordinate
``section(y, p) -> float``; an event is recorded each time the section coordinate crosses an integer upwards
(for an angle-based Poincaré section that is ``Z * theta / 2π``). Specialising by closure instead of passing
functions as arguments keeps numba's on-disk cache usable (with the key of :mod:`sim.jit`), so a second
process starts without recompiling.

Coefficients, error estimator and the quartic dense output are those of Dormand & Prince (1980) and
Shampine (1986), as in ``scipy.integrate.RK45``; the step-size controller follows Hairer, Nørsett & Wanner,
*Solving ODEs I*, II.4 (safety 0.9, growth limited to [0.2, 10], no growth right after a rejection).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sim.jit import jit

# Butcher tableau (Dormand–Prince 5(4)).
_C2, _C3, _C4, _C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
_A21 = 1 / 5
_A31, _A32 = 3 / 40, 9 / 40
_A41, _A42, _A43 = 44 / 45, -56 / 15, 32 / 9
_A51, _A52, _A53, _A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
_A61, _A62, _A63, _A64, _A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
_B1, _B3, _B4, _B5, _B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
# Error weights: fifth-order minus embedded fourth-order solution (last weight multiplies the FSAL stage).
_E1, _E3, _E4, _E5, _E6, _E7 = -71 / 57600, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40
# The same tableau as arrays, for the tangent's stage loop: row j gives stage j's state from K[0..j-1]; row 6 is
# the fifth-order solution (stage 7 of FSAL).
_A = np.array([
    [0.0] * 7,
    [_A21] + [0.0] * 6,
    [_A31, _A32] + [0.0] * 5,
    [_A41, _A42, _A43] + [0.0] * 4,
    [_A51, _A52, _A53, _A54] + [0.0] * 3,
    [_A61, _A62, _A63, _A64, _A65] + [0.0] * 2,
    [_B1, 0.0, _B3, _B4, _B5, _B6, 0.0],
])
_C = np.array([0.0, _C2, _C3, _C4, _C5, 1.0, 1.0])
# Dense output: y(t_old + x h) = y_old + h * sum_j K_j * (P_j . [x, x^2, x^3, x^4]).
DENSE_P = np.array(
    [
        [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
        [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
        [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
    ]
)

_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0

STATUS_OK = 0
STATUS_STEP_UNDERFLOW = 1
STATUS_NOT_FINITE = 2
STATUS_MESSAGES = {
    STATUS_OK: "ok",
    STATUS_STEP_UNDERFLOW: "step size fell below the floating-point resolution of t",
    STATUS_NOT_FINITE: "the state became non-finite (NaN or inf)",
}


@jit
def _dense(y_old, K, h, x, out):
    """Evaluate the quartic interpolant at the fraction ``x`` of the step into ``out``."""
    x2 = x * x
    x3 = x2 * x
    x4 = x3 * x
    n = y_old.size
    for i in range(n):
        acc = 0.0
        for j in range(7):
            acc += K[j, i] * (DENSE_P[j, 0] * x + DENSE_P[j, 1] * x2 + DENSE_P[j, 2] * x3 + DENSE_P[j, 3] * x4)
        out[i] = y_old[i] + h * acc


def make_dopri5(rhs: Callable, section: Callable) -> Callable:
    """Return a compiled integrator specialised to ``rhs`` and ``section`` (see module docstring).

    The returned function ``integrate(y0, t0, t1, p, rtol, atol, h, h_max, fixed_step, ts0, dt_s, k0, y_out,
    t_sec_from, sec_t, sec_y, n_sec0, stop_when_full, v, tan_w, fd_w, fd_eps, tan_from, tan_logs, tan_state)``
    advances from ``t0`` to ``t1`` and returns ``(status, t, y, h, k, n_sec, n_accepted, n_rejected, n_rhs)``:

    - ``rtol``/``atol`` are per-component arrays; ``h`` the first trial step; ``h_max`` the largest step;
      ``fixed_step > 0`` disables error control (order tests).
    - samples: row ``k`` of ``y_out`` holds y(ts0 + k dt_s); rows from ``k0`` on are filled while their time
      lies in [t0, t1]; the next unfilled row is returned, so the call can be chained chunk by chunk.
    - section events after ``t_sec_from`` are appended to ``sec_t``/``sec_y`` from index ``n_sec0``
      (events past the buffer's capacity are counted but not stored); with ``stop_when_full`` the run instead
      stops on the event that fills the buffer, returning that event's time and state (a return map).
    - the tangent (off when ``tan_logs`` is empty; see :class:`Tangent`): ``v`` is the tangent vector and
      ``tan_state`` = [active, crossings left that only normalise, log stretches written], both updated in place so
      that chunks chain; ``tan_w`` and ``fd_w`` weight its renormalisation norm and its forward-difference
      step (``fd_eps`` in that weighted norm); crossings before ``tan_from`` are not renormalised at.
    """

    @jit(captured=(section,))
    def section_time(y_old, K, h, level, s_lo, s_hi, p, work):
        # Illinois regula falsi on the dense output for section(y(x)) = level, x in [0, 1].
        x_lo, x_hi = 0.0, 1.0
        f_lo, f_hi = s_lo - level, s_hi - level
        side = 0
        x = 1.0
        for _ in range(60):
            x = (x_lo * f_hi - x_hi * f_lo) / (f_hi - f_lo)
            _dense(y_old, K, h, x, work)
            f = section(work, p) - level
            if f == 0.0 or abs(x_hi - x_lo) < 1e-15:
                break
            if f * f_hi > 0.0:
                x_hi, f_hi = x, f
                if side == 1:
                    f_lo *= 0.5
                side = 1
            else:
                x_lo, f_lo = x, f
                if side == -1:
                    f_hi *= 0.5
                side = -1
        return x

    @jit(captured=(rhs,))
    def tangent_stages(t, h, ys, K, v, Kv, j_first, j_last, p, fd_w, fd_eps, vs, work):
        # Kv[j] = J(ys[j]) vs for the stages j_first..j_last, vs = v + h sum_l A[j, l] Kv[l]: the variational
        # equation advanced by the trajectory's own stages. J vs by a forward difference of the right-hand side
        # (f(ys[j]) = K[j] is known, so one evaluation a stage), its step fd_eps in the weighted norm of vs.
        # On return vs holds the last stage's tangent (stage 6: v at the end of the step).
        n = v.size
        for j in range(j_first, j_last + 1):
            nrm = 0.0
            for i in range(n):
                acc = 0.0
                for m in range(j):
                    acc += _A[j, m] * Kv[m, i]
                vs[i] = v[i] + h * acc
                nrm += (vs[i] * fd_w[i]) ** 2
            if nrm == 0.0:
                Kv[j, :] = 0.0
                continue
            eps = fd_eps / np.sqrt(nrm)
            for i in range(n):
                work[i] = ys[j, i] + eps * vs[i]
            rhs(t + _C[j] * h, work, p, Kv[j])
            for i in range(n):
                Kv[j, i] = (Kv[j, i] - K[j, i]) / eps

    @jit(captured=(rhs,))
    def vector_field(t, y, p, out):
        rhs(t, y, p, out)

    @jit(captured=(section,))
    def section_slope(y, u, p, fd_w, work):
        # Directional derivative of the section coordinate along u, by a difference of step 1e-4 in the weighted
        # norm: large enough that the coordinate's own size (a sun angle of thousands of cycles) costs no digits.
        nrm = 0.0
        for i in range(y.size):
            nrm += (u[i] * fd_w[i]) ** 2
        if nrm == 0.0:
            return 0.0
        eps = 1e-4 / np.sqrt(nrm)
        for i in range(y.size):
            work[i] = y[i] + eps * u[i]
        return (section(work, p) - section(y, p)) / eps

    @jit(captured=(rhs, section))
    def integrate(y0, t0, t1, p, rtol, atol, h, h_max, fixed_step, ts0, dt_s, k0, y_out,
                  t_sec_from, sec_t, sec_y, n_sec0, stop_when_full, v, tan_w, fd_w, fd_eps, tan_from, tan_logs,
                  tan_state):
        n = y0.size
        K = np.empty((7, n))
        ys = np.empty((7, n))  # stage states (row 0: y, rows 1-5: the stages, row 6: y_new for the tangent)
        y = y0.copy()
        y_new = np.empty(n)
        work = np.empty(n)
        tangent = tan_logs.size > 0
        n_tan = v.size if tangent else 0
        Kv = np.zeros((7, n_tan))
        vs = np.empty(n_tan)
        v_e = np.empty(n_tan)
        f_e = np.empty(n_tan)
        y_e = np.empty(n)
        t = t0
        k = k0
        n_samples = y_out.shape[0]
        n_sec = n_sec0
        cap = sec_t.size
        n_acc = 0
        n_rej = 0
        n_rhs = 1
        rhs(t, y, p, K[0])
        if tangent and tan_state[0] == 1:
            ys[0, :] = y
            tangent_stages(t, 0.0, ys, K, v, Kv, 0, 0, p, fd_w, fd_eps, vs, work)
        s_old = section(y, p)
        # A sample that falls exactly on t0 is the initial state.
        while k < n_samples and ts0 + k * dt_s <= t0:
            if ts0 + k * dt_s >= t0 - 1e-12 * max(1.0, abs(t0)):
                y_out[k, :] = y
            k += 1
        if fixed_step > 0.0:
            h = fixed_step
        h = min(h, h_max)
        just_rejected = False
        status = STATUS_OK
        while t < t1:
            if fixed_step <= 0.0 and h < 1e-15 * max(1.0, abs(t)):
                status = STATUS_STEP_UNDERFLOW
                break
            last = False
            if t + h >= t1:
                h = t1 - t
                last = True
            for i in range(n):
                ys[1, i] = y[i] + h * (_A21 * K[0, i])
            rhs(t + _C2 * h, ys[1], p, K[1])
            for i in range(n):
                ys[2, i] = y[i] + h * (_A31 * K[0, i] + _A32 * K[1, i])
            rhs(t + _C3 * h, ys[2], p, K[2])
            for i in range(n):
                ys[3, i] = y[i] + h * (_A41 * K[0, i] + _A42 * K[1, i] + _A43 * K[2, i])
            rhs(t + _C4 * h, ys[3], p, K[3])
            for i in range(n):
                ys[4, i] = y[i] + h * (_A51 * K[0, i] + _A52 * K[1, i] + _A53 * K[2, i] + _A54 * K[3, i])
            rhs(t + _C5 * h, ys[4], p, K[4])
            for i in range(n):
                ys[5, i] = y[i] + h * (_A61 * K[0, i] + _A62 * K[1, i] + _A63 * K[2, i]
                                       + _A64 * K[3, i] + _A65 * K[4, i])
            rhs(t + h, ys[5], p, K[5])
            for i in range(n):
                y_new[i] = y[i] + h * (_B1 * K[0, i] + _B3 * K[2, i] + _B4 * K[3, i]
                                       + _B5 * K[4, i] + _B6 * K[5, i])
            rhs(t + h, y_new, p, K[6])
            n_rhs += 6
            if fixed_step > 0.0:
                err = 0.0
            else:
                # The error norm is the trajectory's alone: the tangent is a linear by-product that is renormalised
                # every return, and leaving it out keeps the step sequence -- so the section points and the label --
                # exactly those of the same run without it. Its stages are then the derivative of the accepted
                # numerical step, whose accuracy follows the trajectory's tolerance.
                acc = 0.0
                for i in range(n):
                    e = h * (_E1 * K[0, i] + _E3 * K[2, i] + _E4 * K[3, i] + _E5 * K[4, i]
                             + _E6 * K[5, i] + _E7 * K[6, i])
                    sc = atol[i] + rtol[i] * max(abs(y[i]), abs(y_new[i]))
                    acc += (e / sc) ** 2
                err = np.sqrt(acc / n)
                if not np.isfinite(err):
                    err = 1e10
            if err > 1.0:
                h *= max(_MIN_FACTOR, _SAFETY * err ** -0.2)
                n_rej += 1
                just_rejected = True
                continue
            finite = True
            for i in range(n):
                if not np.isfinite(y_new[i]):
                    finite = False
            if not finite:
                status = STATUS_NOT_FINITE
                break
            t_new = t1 if last else t + h
            # The tangent through the accepted step only (a rejected step costs it nothing).
            tan_step = tangent and tan_state[0] == 1
            if tan_step:
                ys[0, :] = y
                ys[6, :] = y_new
                tangent_stages(t, h, ys, K, v, Kv, 1, 6, p, fd_w, fd_eps, vs, work)
                n_rhs += 6
            # Fixed-rate samples inside this step.
            while k < n_samples:
                tk = ts0 + k * dt_s
                if tk > t_new:
                    break
                _dense(y, K, h, (tk - t) / h, work)
                y_out[k, :] = work
                k += 1
            # Section events inside this step. The tangent's value at a crossing is a_scale * (its dense output)
            # - b_flow * f(y): each renormalisation inside the step rescales it and removes a multiple of the flow.
            s_new = section(y_new, p)
            a_scale, b_flow = 1.0, 0.0
            renormalised = False
            activate = False
            if s_new >= s_old:
                level = np.floor(s_old) + 1.0
                while level <= s_new:
                    x = section_time(y, K, h, level, s_old, s_new, p, work)
                    te = t + x * h
                    if tan_step and tan_state[0] == 1 and te >= tan_from:
                        # The section map's tangent: the flow's tangent moved along the flow onto the section
                        # (w = v - f (dg.v)/(dg.f)), i.e. each neighbour taken at its own crossing.
                        _dense(y, K, h, x, work)
                        _dense(v, Kv, h, x, v_e)
                        vector_field(te, work, p, f_e)
                        for i in range(n_tan):
                            v_e[i] = a_scale * v_e[i] - b_flow * f_e[i]
                        y_e[:] = work
                        c = section_slope(y_e, v_e, p, fd_w, work) / section_slope(y_e, f_e, p, fd_w, work)
                        nrm = 0.0
                        for i in range(n_tan):
                            nrm += ((v_e[i] - c * f_e[i]) * tan_w[i]) ** 2
                        nrm = max(np.sqrt(nrm), 1e-300)
                        n_rhs += 1
                        if tan_state[1] > 0:
                            tan_state[1] -= 1
                        else:
                            tan_logs[tan_state[2]] = np.log(nrm)
                            tan_state[2] += 1
                        b_flow = (b_flow + c) / nrm
                        a_scale /= nrm
                        renormalised = True
                        if tan_state[2] >= tan_logs.size:
                            tan_state[0] = 0
                    elif tangent and tan_state[0] == 0 and te >= tan_from and tan_state[2] < tan_logs.size:
                        activate = True
                    if te >= t_sec_from:
                        if n_sec < cap:
                            sec_t[n_sec] = te
                            _dense(y, K, h, x, work)
                            sec_y[n_sec, :] = work
                        n_sec += 1
                        if stop_when_full and n_sec >= cap:
                            return status, te, work.copy(), h, k, n_sec, n_acc + 1, n_rej, n_rhs
                    level += 1.0
            s_old = s_new
            y[:] = y_new
            K[0, :] = K[6, :]
            t = t_new
            n_acc += 1
            if tan_step and tan_state[0] == 1:
                for i in range(n_tan):
                    v[i] = a_scale * vs[i] - b_flow * K[0, i]
                if renormalised:  # J(y) v anew: the flow part removed from v has no stored derivative
                    ys[0, :] = y
                    tangent_stages(t, 0.0, ys, K, v, Kv, 0, 0, p, fd_w, fd_eps, vs, work)
                    n_rhs += 1
                else:
                    Kv[0, :] = Kv[6, :]
            elif activate:  # v (as given) is the tangent from this step's end; its first crossing only normalises
                tan_state[0] = 1
                tan_state[1] += 1
                ys[0, :] = y
                tangent_stages(t, 0.0, ys, K, v, Kv, 0, 0, p, fd_w, fd_eps, vs, work)
                n_rhs += 1
            if fixed_step <= 0.0:
                if err == 0.0:
                    factor = _MAX_FACTOR
                else:
                    factor = min(_MAX_FACTOR, _SAFETY * err ** -0.2)
                if just_rejected:
                    factor = min(1.0, factor)
                h = min(h * factor, h_max)
            just_rejected = False
        return status, t, y, h, k, n_sec, n_acc, n_rej, n_rhs

    return integrate


@dataclass(frozen=True)
class Tangent:
    """A tangent vector carried with the trajectory, renormalised at each section crossing: the section map's
    largest exponent (its log stretch per return lands in :attr:`Trajectory.tangent_log_stretch`).

    ``v0`` is the starting direction (norm 1 in ``weights``). ``active`` True: ``v0`` is the tangent at ``t0``
    (a start on the section; every crossing after ``from_s`` gives a log stretch). False: the tangent starts at
    the end of the step holding the first crossing after ``from_s`` (a labelling run's transient costs it
    nothing) and its first crossing only normalises it. The ``align`` crossings after that (or after ``t0``) only
    normalise too: the tangent turns into the most expanding direction before it is measured, so a slowly
    contracting orbit's estimate is not biased by the decay of a random start. ``weights`` (1 / scale, 0 for a
    cyclic coordinate left
    out of the section state) weight the renormalisation norm; ``fd_weights`` (1 / scale, every component) size
    the forward-difference step ``fd_step`` of J v. After ``returns`` log stretches the tangent stops.
    """

    v0: np.ndarray
    weights: np.ndarray
    fd_weights: np.ndarray
    returns: int
    from_s: float = 0.0
    active: bool = False
    fd_step: float = 1e-7
    align: int = 0

    def __post_init__(self) -> None:
        if self.returns < 1:
            raise ValueError(f"Tangent.returns must be >= 1, got {self.returns}")
        if self.align < 0:
            raise ValueError(f"Tangent.align must be >= 0, got {self.align}")
        if not 0 < self.fd_step < 1e-2:
            raise ValueError(f"Tangent.fd_step must be in (0, 0.01), got {self.fd_step}")


@dataclass(frozen=True)
class Trajectory:
    """What a driven integration produced: samples on the fixed grid, section events, and (with a
    :class:`Tangent`) the tangent's log stretch ln(|w_k| / |w_(k-1)|) per section return."""

    t_s: np.ndarray
    y: np.ndarray
    section_t_s: np.ndarray
    section_y: np.ndarray
    n_section_events: int
    y_end: np.ndarray
    t_end_s: float
    status: int
    n_accepted: int
    n_rejected: int
    n_rhs: int
    tangent_log_stretch: np.ndarray = field(default_factory=lambda: np.empty(0))

    @property
    def ok(self) -> bool:
        return self.status == STATUS_OK

    @property
    def message(self) -> str:
        return STATUS_MESSAGES[self.status]


def solve(
    integrate: Callable,
    y0: np.ndarray,
    t0: float,
    t1: float,
    p,
    *,
    rtol: np.ndarray,
    atol: np.ndarray,
    h_max: float,
    sample_dt: float | None,
    sample_from: float | None = None,
    section_from: float | None = None,
    section_capacity: int = 0,
    stop_when_full: bool = False,
    first_step: float | None = None,
    fixed_step: float = 0.0,
    chunk: float | None = None,
    on_chunk: Callable[[float, np.ndarray], bool] | None = None,
    tangent: Tangent | None = None,
) -> Trajectory:
    """Drive a :func:`make_dopri5` integrator from ``t0`` to ``t1`` in chunks.

    ``sample_dt`` None records no samples (a return map needs only the section). With ``stop_when_full`` the
    run ends on the section event that fills the ``section_capacity`` buffer: ``y_end`` and ``t_end_s`` are
    that event's state and time (capacity 1: the next return of a Poincaré map), or ``t1``'s if none came.
    ``on_chunk(t, y)`` is called after each chunk (progress bars, stop conditions); returning False stops the
    run early and the partial trajectory is returned. A solver failure also returns what was computed.
    ``tangent`` carries a tangent vector with the run (:class:`Tangent`; it does not change the step sequence).
    """
    if not t1 > t0:
        raise ValueError(f"t1 must exceed t0 (t0={t0}, t1={t1})")
    if sample_dt is not None and sample_dt <= 0:
        raise ValueError(f"sample_dt must be > 0, got {sample_dt}")
    if stop_when_full and section_capacity < 1:
        raise ValueError("stop_when_full needs a section buffer (section_capacity >= 1)")
    t0, t1 = float(t0), float(t1)
    ts0 = t0 if sample_from is None else float(sample_from)
    if sample_dt is None:
        n_samples, sample_dt = 0, 1.0  # the integrator's sample grid, never reached with no rows to fill
    else:
        n_samples = max(0, int(np.floor((t1 - ts0) / sample_dt + 1e-9)) + 1)
    y_out = np.full((n_samples, y0.size), np.nan)
    sec_t = np.empty(section_capacity)
    sec_y = np.empty((section_capacity, y0.size))
    t_sec_from = t0 if section_from is None else float(section_from)
    h_max, sample_dt, fixed_step = float(h_max), float(sample_dt), float(fixed_step)
    h = float(first_step) if first_step is not None else min(h_max, (t1 - t0) / 100)
    chunk = (t1 - t0) if chunk is None else chunk
    t, y, k, n_sec = t0, np.asarray(y0, dtype=float).copy(), 0, 0
    n_acc = n_rej = n_rhs = 0
    status = STATUS_OK
    if tangent is None:
        v = tan_w = fd_w = tan_logs = np.empty(0)
        tan_state, fd_step, tan_from = np.zeros(3, dtype=np.int64), 1e-7, t0
    else:
        v = np.asarray(tangent.v0, dtype=float).copy()
        tan_w, fd_w = (np.asarray(w, dtype=float) for w in (tangent.weights, tangent.fd_weights))
        if not v.shape == tan_w.shape == fd_w.shape == np.shape(y0):
            raise ValueError("the tangent's v0, weights and fd_weights must have the state's shape")
        tan_logs = np.empty(tangent.returns)
        tan_state = np.array([int(tangent.active), tangent.align, 0], dtype=np.int64)
        fd_step, tan_from = float(tangent.fd_step), float(tangent.from_s)
    while t < t1:
        t_stop = min(t1, t + chunk)
        if t1 - t_stop < 1e-9 * chunk:
            t_stop = t1
        status, t, y, h, k, n_sec, a, r, f = integrate(
            y, t, t_stop, p, rtol, atol, h, h_max, fixed_step, ts0, sample_dt, k, y_out,
            t_sec_from, sec_t, sec_y, n_sec, stop_when_full, v, tan_w, fd_w, fd_step, tan_from, tan_logs, tan_state,
        )
        n_acc, n_rej, n_rhs = n_acc + a, n_rej + r, n_rhs + f
        if status != STATUS_OK or (stop_when_full and n_sec >= section_capacity):
            break
        if on_chunk is not None and on_chunk(t, y) is False:
            break
    n_stored = min(n_sec, section_capacity)
    return Trajectory(
        t_s=ts0 + sample_dt * np.arange(k),
        y=y_out[:k],
        section_t_s=sec_t[:n_stored],
        section_y=sec_y[:n_stored],
        n_section_events=n_sec,
        y_end=y,
        t_end_s=t,
        status=status,
        n_accepted=n_acc,
        n_rejected=n_rej,
        n_rhs=n_rhs,
        tangent_log_stretch=tan_logs[: tan_state[2]].copy(),
    )
