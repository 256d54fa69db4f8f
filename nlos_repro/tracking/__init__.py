"""Observer-based fuzzy H-infinity tracking control of Section IV: the well-posed variant.

What the paper states, and why it is run only as a diagnostic
--------------------------------------------------------------
The paper designs ``u = sum_j alpha_j K_j (X_hat_bar - X_bar_r)`` for the 23-state system
(26) by the two-step LMI procedure (49), (53)-(55). For a fixed heading theta_i the pose
block of (26) is ``X + B(theta_i) u``: the direction perpendicular to the heading cannot
be moved by u, and the bias states F, S are not controllable either (with sum b_i = 1
they have an eigenvalue 1). So (46) with Q_bar_1 > 0 has no solution with finite P_1:
:func:`as_stated_step1` solves (49) as printed and reports what the solver does
(status, W_1 collapsing, the check of (46) failing).

The variant used for the figures
--------------------------------
It keeps the paper's structure: a fuzzy observer for the augmented state (26) with both
smoothing models embedded, a fuzzy state-feedback tracking law, the reference model (33)
with A_r = 0.3 I, B_r = I - A_r, the closed loop (41) and the two-step LMI design
(Step 1 (49), Step 2 (53)-(55)), checked on (43). What changes is the tracked state:

* Tracking error in the robot frame along the reference-model trajectory (Kanayama et
  al. 1990)::

      e = [R(theta)^T (p_r - p); theta_r - theta],

  with p_r the position of X_r(t) and theta_r the heading of its chord X_r(t) -> X_r(t+1),
  so that the reference is itself an exact unicycle path with step length dd_r(t) and turn
  dth_r(t). The control is ``u = u_ff + sum_l beta_l K_l e_hat - f_hat`` with the chord
  feed-forward ``u_ff = (dd_r, dth_r)`` (with e = 0 and no disturbance the robot lands on
  the reference), the fuzzy feedback on the estimated error e_hat (from the observer's
  pose), and the actuator-bias estimate f_hat = M_f^T F_hat cancelled (the paper's remark
  that Delta d* "can almost cancel the actuator signal f(t)").
* The exact error dynamics are derived with sympy (:func:`error_model_expr`) and
  linearized at e = 0: ``e(t+1) = A(dd_r, dth_r) e + B(dth_r) (du + f - f_hat) + H_v v``,
  controllable whenever dd_r != 0. The controller rules are operating points of the
  reference's step length and turn (premises known in advance), memberships triangular.
* The observer is the paper's fuzzy observer (32) for X_bar = [F; S; X] of (26) with the
  27 pose rules (coefficients scaled as the configuration does); its gains come from Step 2.
* The closed loop for (43) is ``xi = [e; X_r; e_bar]``: e couples to the observer error
  through ``e_hat - e = G(theta) e_bar_X`` (G = diag(R(theta)^T, 1), the linearization of
  the error map) and ``f - f_hat``. G(theta) and the rotation in H_v are interpolated
  over the observer's heading rules like B(theta) in (9) (``construction="interpolation"``),
  which leaves the headings between the rules outside the certificate; with
  ``construction="sector"`` the rules are the vertices of polygons around the unit circle
  (headings) and around the arc of turns, with memberships that reproduce (cos, sin) exactly,
  so (43) on the vertex blocks covers every heading, turn and speed in range
  (:func:`nlos_repro.fuzzy.sector_heading_model`, :func:`controller_vertices`).

Every choice is a field of :class:`TrackingDesign` with the paper's value and the reason
(:meth:`TrackingDesign.deviations`).

Modules
-------
:mod:`~nlos_repro.tracking.settings`
    :class:`TrackingDesign`, every setting with the paper's value and the reason.
:mod:`~nlos_repro.tracking.error_model`
    The robot-frame error, its exact dynamics (sympy) and linearization.
:mod:`~nlos_repro.tracking.observer`
    The observer's system (26)/(32), the reference model (33), the controller rules.
:mod:`~nlos_repro.tracking.design`
    The two-step design (49), (53)-(55) and the check of (43) on (41).
:mod:`~nlos_repro.tracking.as_stated`
    Step 1 (49) as printed, as a diagnostic.
:mod:`~nlos_repro.tracking.simulate`
    The closed loop on the nonlinear plant (24), the ratio (61), the tracking RMSE.
:mod:`~nlos_repro.tracking.bias_estimation`
    How observable each bias is along a run, and the Kalman filter that estimates them.
:mod:`~nlos_repro.tracking.gain`
    The worst-case energy gain of the linearized closed loop along a run, against rho*.
:mod:`~nlos_repro.tracking.running_loop`
    The loop that runs (TDOA output, premises at the estimate) and its vertex certificate over cells.
:mod:`~nlos_repro.tracking.robust_loop`
    A robust Step 2 whose certificate covers the loop that runs on a domain min_k ||p - r_k|| >= d_min.
:mod:`~nlos_repro.tracking.fuzziness`
    How fuzzy the controller is (rule gains, memberships) and how much (49) leaves open.
:mod:`~nlos_repro.tracking.bound`
    How tight rho* is for the covering (sector) designs: variants against the gain of the loop that runs.

The public names of all of them are available from this package.
"""


from . import (as_stated, bias_estimation, bound, design, error_model, fuzziness, gain, observer, robust_loop,
               running_loop, settings, simulate)
from .as_stated import *  # noqa: F401,F403
from .bias_estimation import *  # noqa: F401,F403
from .bound import *  # noqa: F401,F403
from .design import *  # noqa: F401,F403
from .error_model import *  # noqa: F401,F403
from .fuzziness import *  # noqa: F401,F403
from .gain import *  # noqa: F401,F403
from .observer import *  # noqa: F401,F403
from .robust_loop import *  # noqa: F401,F403
from .running_loop import *  # noqa: F401,F403
from .settings import *  # noqa: F401,F403
from .simulate import *  # noqa: F401,F403

#: The union of the modules' public names (each module's ``__all__``).
__all__ = [name for module in (settings, error_model, observer, design, gain, as_stated, simulate,
                                                 bias_estimation, running_loop, robust_loop, bound, fuzziness)
           for name in module.__all__]
