"""The project's one colour per regime (Okabe–Ito, colour-blind safe), in a module of its own so that the figures
(:mod:`sim.plots`) and the service's dashboard share it without the dashboard importing matplotlib."""

REGIME_COLORS = {
    "periodic": "#0072B2",
    "quasi_periodic": "#E69F00",
    "chaotic": "#D55E00",
    "uncertain": "#999999",
    "unknown": "#000000",
}
