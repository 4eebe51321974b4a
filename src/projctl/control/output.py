"""What a control step returns: :class:`ControlOutput`, the compiled controller's own result.

``update`` and ``torque`` hand back the compiled controller's result object
(``projctl._core.ControlOutput``, C++ ``projctl::StepOutput``). Its arrays are read-only views
on buffers that the controller owns: valid until the controller's next call of the same
entry point, which overwrites them. Keep a step with ``out.copy()`` (or one array with
``out.tau_a.copy()``).

Its attributes, all read-only:

* tau_a: the motor torque sent [N m] (finite; within the limits when limits are set).
* tau_par: the tangential torque P tau (N) [N m].
* tau_perp: [tau_a; 0] - tau_par, the impotent normal component (N) [N m], eqs. (8)-(9).
* tau_min_norm: the minimum-norm motor torque (15) of the demand [N m], before the limits.
* allocation: the allocation's result (``tau_a``, ``method``, ``status``,
  ``tangential_error`` = ||P1 tau_a - P tau_par|| [N m], ``demand`` = ||P tau_par|| [N m],
  ``limit_ratio`` = max_i |tau_a,i| / tau_max,i, ``clipped``, ``relative_error``), or
  None for the baseline torque forms.
* x, x_d: the task value and the desired value.
* q, qdot: the state the law used [rad], [rad/s] (the estimate, from ``update``).
* phi: the closure residual at that state [m, rad].
* qdd: the joint acceleration the law commands [rad/s^2] (zero for the set-point law).
* assumption1_margin, actuation_margin, task_margin: singular-value margins
  (sigma_min(A_p), sigma_min(Z_a), sigma_min(Lambda P)).
* near_singular: a margin, or the product of the actuation and task margins, is below the
  controller's ``singular_margin`` (``projctl._core.near_singular``).
* runaway: the commanded acceleration alone would move a joint by more than 0.1 rad (or m)
  in one control period, (1/2) max |qdd| T^2 > 0.1: a torque out of proportion.
* estimator_jump: the passive-joint estimate has jumped since the last reset (see
  :data:`projctl.core.status.ESTIMATOR_JUMP`).
* restarted: the estimator restarted from its estimate at this step (a gap longer than
  its ``max_gap``).
* status: the step's status (:data:`projctl.core.status.STATUSES`): ``"invalid"`` first,
  then ``"estimator-jump"``, ``"near-singular"``, ``"runaway"``, then the allocation's status
  (``"baseline"`` without one).
"""

from __future__ import annotations

from .. import _core

ControlOutput = _core.ControlOutput

__all__ = ["ControlOutput"]
