"""Least-squares identification of the disturbance polynomial of Eqn 14 (Sec. III-B: Eqns 14-17,
Figs. 10-12, Table I) on the simulated real plant.

    gimbal-gym identify --out results/ident [--loop open|closed|auto] [--plant FILE]
    python -m gimbal_agents.identify_disturbance --out DIR      (the same command)

writes ``DIR/identification.json`` (schema below), ``DIR/fig11_torques.png`` and
``DIR/fig12_estimated_vs_real.png``. The package's rooms: ``basis`` (Eqn 14's 37 terms, read from
the Rust core), ``experiments``, ``plant``, ``runs`` (open and closed loop), ``fit`` (least
squares and the measures of a fit), ``identification`` (the whole procedure, Table I),
``figures``, ``cli``.

**Procedure (Fig. 10, "Open loop block diagram").** For each experiment, the commanded motion
``r_d(t)`` (azimuth sine, elevation cosine) goes through the *ideal* inverse dynamics, giving
``u_d = T_ac`` (N m). ``u_d`` drives the real plant **open loop** through its normal actuation
path (T2V of Fig. 9 at the measured rates, then the motors), held over each control period from
its start. The plant starts at the commanded initial state (the elevation cosine displaced and at
rest, the azimuth sine at zero with its full rate). The second ideal inverse, of the *measured*
motion (encoder angles, the 100 Hz filtered gyro's joint rates and their backward difference over
``accel_window`` samples, Sec. III-B), gives ``u'_d = T_ma``, and ``b = T_da = u'_d - u_applied``
(Eqn 17) is the plant's own ``delta_u_measured`` signal, the one place the residual is computed.
Both inverses are the controller's ideal model: the paper's Table values with the inertia
off-diagonals zeroed and the CoGs on the axes, consistent formulation, static level base
(``gg.Params.default().ideal()``; the plant's residual uses the same one whatever the plant's own
parameters, so a plant file's ``options.residual_model`` is set to ``ideal`` here). The rows of
``A`` (Eqn 15) are the 37 regressors of Eqn 14 (``regressors``, the basis of
``src/plant/disturbance/polynomial.rs``, exported by the core as ``POLYNOMIAL_BASIS``,
``PAPER_POLYNOMIAL`` and ``polynomial_regressors``) evaluated on the measured state, and
``A k = b`` is solved per axis in the least-squares sense.

**Closed loop (``loop="closed"``).** A plant whose disturbance destabilizes the open loop (a
negative stiffness, as a CoG offset above an axis gives) runs away from the command and diverges
within a fraction of a second. The same experiments then run with a PID in the loop, the
``paper`` regime's cascaded PID (``gg.controllers.PID(regime="paper")``), and the same
``b = u'_d - u_applied`` is regressed, ``u_applied`` being the torque the plant received from the
PID. The paper regime's PID is a loose loop: it holds a negative stiffness, yet the plant departs
from the command by a fraction of its amplitude, and those departures are what make the 37
regressors independent (on the commanded motion they have rank 8, see below). The ``tuned``
regime's PID holds the plant so closely on the command that the regression is nearly rank 8.
``loop="auto"`` (the default) runs open loop and, when an experiment diverges there (the plant's
state non-finite, a joint rate above the core's divergence bound, or an angle more than
``runs.MAX_DEPARTURE_RAD``, a quarter turn, from the command), reruns every experiment closed
loop; ``loop="open"`` then fails with an error that says so.

What the closed loop costs: its regression is about ten times worse conditioned than the open
loop's (condition number about 5e3 against 420 on the default plant), because the PID holds the
motion near the rank-8 commanded motion. Errors of the measured residual that the open loop
tolerates - the sensing chain's delay of the acceleration (about 7 ms; 13-25 % of the residual's
RMS on the paper's experiments) and the motors' lag behind the torque the plant received (2-3 %) -
are amplified accordingly. On the
default plant, closed loop, the joint fit's held-out R^2 is -0.84 on the azimuth and 0.96 on the
elevation, against 0.98 and 0.97 open loop. On a plant whose residual Eqn 14 represents exactly,
with ideal torque sources and sensors, the closed loop recovers an open-loop-unstable disturbance
(a CoG above the elevation axis) on fresh states within 3 % (tests/python/test_identify.py). Use
the closed loop where the open loop cannot run.

**Experiments.** The paper's three: (1) 10 deg @ 2 Hz azimuth and 7 deg @ 2 Hz elevation,
(2) 3 deg @ 5 Hz on both, (3) 5 deg @ 4 Hz on both; azimuth sines and elevation *cosines*. The
paper does not say which waveform the identification used on the elevation axis; its Reference
Sets and both hardware examples use elevation cosines, and in quadrature the regression is much
better conditioned: on the default plant the column-scaled condition number of the joint fit is
about 420 with cosines against 4800 with sines (an in-phase sine makes ``theta`` nearly a
multiple of ``psi``). The held-out experiment, on which no coefficient set is fitted, is
6 deg @ 3 Hz on both axes: a frequency between the fitted ones and an amplitude none of them has.

**Solver and conditioning.** The columns of ``A`` are scaled to unit norm and the system is
solved by SVD; singular values below ``rcond`` (1e-10) of the largest count as zero (that sets
the reported rank; a rank-deficient fit is the minimum-norm solution). The joint fit must be of
full rank 37, or identification fails with an error naming the unexcited terms. On the
*commanded* motion the 37 regressors have rank 8 (every regressor of two same-frequency
sinusoids in quadrature is a trigonometric polynomial of degree <= 4, and ``psi^2/A^2 +
theta^2/B^2 = 1``): only the plant's own departures from the command - the start-up transient,
the slow drift that makes the open-loop response "not oscillate around 0 deg", the harmonics of
the nonlinear disturbance - make the regression full rank. Each single experiment is therefore
badly conditioned (condition number 2e4-7e4) and the sensing chain's errors (the 10-sample
difference and the filter delay the acceleration by about 7 ms) are amplified into very different
coefficient sets, as the paper's Table I reports; each set fits its own data and fails on the
others (Fig. 12). The joint fit over the three frequencies is far better conditioned.

**The plant.** By default the ``paper`` preset's plant for ``--seed`` (the nominal gimbal with
Eqns 18-19, 16-bit encoders, the 100 Hz gyro filter, 10-sample difference). ``--plant FILE`` takes
a full plant JSON (``gg.randomize.sample``'s form), used as it is, or a bare params JSON, which
replaces the gimbal of the default plant as ``gimbal-gym bench --plant`` does
(``gimbal_gym.plantfile``).

**identification.json**::

    {"basis": [37 term names: entry i is k(i+1)],
     "coefficients": {"yaw": [37], "pitch": [37]},       # joint fit on all experiments
     "fit": {"rank", "cond", "rcond", "samples", "rms_residual": {yaw, pitch}, "singular_values"},
     "true_coefficients": {"yaw", "pitch"} | null, "true_coefficients_note": str,
     "true_vs_fit": {"yaw": [{"k", "term", "true", "fit", "rel_error", "true_contribution_rms",
                              "fit_contribution_rms"}], "pitch": [...]},   # the true terms
     "experiments": [{"name", "label", "reference", "samples", "saturated_fraction",
                      "commanded_motion_rank", "measured_motion_rank",
                      "fit": {rank, cond, rms_residual, coefficients}}],
     "table_i": [{"experiment", "k1_a", "k37_a", "paper_k1_a", "paper_k37_a", "rank", "cond"}],
     "held_out": {"name", "label", "reference", "yaw": {...}, "pitch": {...},
                  "r2": {yaw, pitch},                    # the joint fit's R^2 on the held-out run
                  "single_r2": {experiment name: {yaw, pitch}}},  # each single set's R^2 there
     "cross_application": {"fig12": [{"coefficients_from", "applied_to",
                                      "yaw": {"real_rms", "error_rms", "r2"}, "pitch": {...}}],
                           "relative_error": {"yaw": [[from x to]], "pitch": [[...]]},
                           "r2": {"yaw": [[from x to]], "pitch": [[...]]}},
     "fig11_magnitudes": {"experiment", "T_ac_peak_nm", "T_ma_peak_nm", "T_da_rms_nm",
                          "T_da_peak_nm"},
     "plant": {"source", ...plant-file description, "config": the plant dict},
     "settings": {"loop": "open" | "closed", "loop_reason": str, "loop_requested",
                  "controller" (closed loop: {"description", "config"}), "duration_s", "seed",
                  "signals", "rcond", "control_dt", ...},
     "notes": [...], "files": [...], "wall_time_s"}

Coefficients are in N m per unit of the regressor (rad, rad/s). Every R^2 is ``1 - SSE/SST``
against the *measured* residual ``T_da`` of the experiment it is evaluated on (``SST`` the sum
of squares about its mean; null where it is constant): ``held_out.r2`` the joint fit's on the
held-out experiment, ``held_out.single_r2`` each single data set's coefficients there,
``cross_application.r2[axis][i][j]`` set ``i``'s coefficients on experiment ``j``'s data (the
diagonal is each set's own fit). ``fig11_magnitudes`` are Fig. 11's curves on the first
experiment's azimuth (N m): the peak of ``T_ac`` (the ideal inverse of the command), of ``T_ma``
(of the measured motion), and the RMS and peak of ``T_da``. The true coefficients are given
when the plant's disturbance is polynomial (Eqns 18-19 times ``paper_scale``, an Eqn 14
``polynomial`` and a ``constant``, which is a bias). They describe the disturbance torque only:
the effective disturbance that ``b`` measures also holds the plant's departures from the ideal
model (inertia off-diagonals, motor dynamics), which Eqn 14 can only approximate.

Exit status: 0 done; 1 the disturbance cannot be identified (no excitation, a rank-deficient
regression, a diverging or unsupported plant); 2 usage errors (arguments, a bad ``--plant``,
``--experiments`` or ``--loop``, an unwritable ``--out``). Errors are one line on stderr; a
failed run writes nothing (an earlier identification.json stays as it was). Every file is
written atomically (temporary file in the same directory, fsync, rename).
"""

from __future__ import annotations

from .basis import AXES, BASIS, N_TERMS, PAPER_COEFFICIENTS, regressors
from .cli import main
from .errors import DivergenceError, IdentificationError
from .experiments import HELD_OUT, PAPER_EXPERIMENTS, Experiment, experiment, load_experiments
from .figures import figures, write_figures, write_json
from .fit import RCOND, Fit, fit_runs, solve, true_coefficients
from .identification import LOOP_MODES, PAPER_TABLE_I, identify, identify_with_traces, table_i, table_i_markdown
from .plant import default_plant, plant_from_file
from .runs import LOOPS, MAX_DEPARTURE_RAD, Run, closed_loop_controller, run_experiment

__all__ = [
    "AXES",
    "BASIS",
    "HELD_OUT",
    "LOOPS",
    "LOOP_MODES",
    "MAX_DEPARTURE_RAD",
    "N_TERMS",
    "DivergenceError",
    "IdentificationError",
    "PAPER_COEFFICIENTS",
    "PAPER_EXPERIMENTS",
    "PAPER_TABLE_I",
    "RCOND",
    "Experiment",
    "Fit",
    "Run",
    "closed_loop_controller",
    "default_plant",
    "experiment",
    "figures",
    "fit_runs",
    "identify",
    "identify_with_traces",
    "load_experiments",
    "main",
    "plant_from_file",
    "regressors",
    "run_experiment",
    "solve",
    "table_i",
    "table_i_markdown",
    "true_coefficients",
    "write_figures",
    "write_json",
]
