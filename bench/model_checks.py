"""Prints the model's acceptance figures (issue 2): steady-state error at the rated point, energy-balance error,
and the stator-current mesh lines with and without mesh excitation. The tests assert bounds on the same
quantities (tests/sim/test_simulate.py); this prints the values.

    python bench/model_checks.py
"""

from __future__ import annotations

from scipy.integrate import simpson

from sim import model as M
from sim import motor as mot
from sim.params import OperatingPoint
from sim.simulate import SolverOptions, simulate, summary
from sim.spectrum import line_level_db, spectrum_db

PERIODIC = OperatingPoint(damping_ratio=0.18)


def main() -> None:
    r = simulate("paper", OperatingPoint(current_a=None, load_torque_nm=43.5), duration_s=1.0, transient_s=1.0)
    s = summary(r)
    m = r.model.preset.motor
    slip = mot.slip_for_torque(m, s["torque_e_mean_nm"], 380.0)
    i1 = mot.circuit(m, slip, 380.0).stator_current_a
    print(f"rated point (43.5 N m, 380 V): mean T_e {s['torque_e_mean_nm']:.3f} N m; slip {s['slip_mean']:.5f} vs "
          f"T-circuit {slip:.5f} ({(s['slip_mean'] / slip - 1):+.2%}); I_1 {s['stator_rms_a']:.3f} A vs {i1:.3f} A "
          f"({(s['stator_rms_a'] / i1 - 1):+.2%})")
    r = simulate("paper", OperatingPoint(), duration_s=0.2, transient_s=0.3,
                 options=SolverOptions(rtol=1e-8, sample_rate_hz=200000))
    d = M.diagnostics(r.states, r.model.system)
    n = int(round(0.2 * 50)) * int(round(r.fs_hz / 50)) + 1
    t, d = r.t_s[:n], d[:n]
    e_in = simpson(d[:, M.D_P_IN], x=t)
    e_out = sum(simpson(d[:, k], x=t) for k in range(M.D_P_COPPER, M.D_P_LOAD + 1))
    stored = sum(d[-1, k] - d[0, k] for k in (M.D_E_KINETIC, M.D_E_ELASTIC, M.D_E_MAGNETIC))
    print(f"energy balance over 10 supply periods: input {e_in:.3f} J, residual {(e_in - e_out - stored) / e_in:+.2e}"
          " of the input")
    for label, op in (("with mesh excitation", PERIODIC),
                      ("without (ε = e = μ = 0)", OperatingPoint(damping_ratio=0.18, stiffness_variation=0,
                                                                   error_amplitude=0, friction_coefficient=0))):
        r = simulate("paper", op, duration_s=1.0, transient_s=1.0)
        f, db = spectrum_db(r.i_abc_a[:, 0], r.fs_hz)
        fm = summary(r)["mesh_frequency_hz"]
        lines = {f"50{'+' if sgn > 0 else '-'}{k}fm": line_level_db(f, db, abs(50 + sgn * k * fm))
                 for k in (1, 2) for sgn in (1, -1)}
        print(f"i_a lines {label} (ζ 0.18, dB re fundamental, prominence over ±5 Hz median): "
              + ", ".join(f"{k} {lv:.1f} ({pr:+.1f})" for k, (lv, pr) in lines.items()))


if __name__ == "__main__":
    main()
