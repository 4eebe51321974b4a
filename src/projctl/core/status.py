"""The status vocabulary of an allocation and a control step, declared once.

The compiled kernels report a status as its index in :data:`STATUSES`.

* ``"ok"``: the motors produce the tangential torque P tau_par exactly, no limit active;
* ``"limited"``: exact, with some torque limit active;
* ``"clipped"``: no torque within the limits produces P tau_par; the best bounded one is sent;
* ``"unreachable"``: Proposition 2 fails: part of P tau_par lies outside range(P1);
* ``"invalid"``: the law produced a non-finite torque; zero torque is sent;
* ``"preload-unmet"``: the ``preload`` allocation produces P tau_par within the limits, but no
  such torque keeps every motor's sign and floor: the one of smallest floor violation is sent;
* ``"contact-unmet"``: no torque within the limits produces P tau_par and keeps every
  contact's wrench in its friction pyramid, above its normal floor and with its centre of
  pressure in its sole (a foot would slip, lift or tip): the torque of least tangential error
  that keeps them is sent (the closest motion the contacts allow; where no torque keeps them
  at all, the limits' fallback);
* ``"baseline"``: a baseline torque form (no projected allocation);
* ``"near-singular"`` (a control step only): a margin (Assumption 1, actuation, task) is below
  the controller's ``singular_margin``, or the product of the actuation and task margins is
  (the motor torque amplifies the task command by up to ||M|| / (sigma_act sigma_task)): the
  law is leaving its domain, and its torques grow out of proportion. The allocation's own status is kept in ``ControlOutput.allocation``;
* ``"runaway"`` (a control step only): the acceleration the law commands would alone move a
  joint by more than 0.1 rad (or m) within one control period, (1/2) max |qdd| T^2 > 0.1: a
  sampled-data law assumes a period changes little, so its torque has grown out of proportion
  whatever the margins (a tracking error far too large, a state past a singularity). The
  ``singular_torque_cap`` applies to it as to a near-singular step;
* ``"estimator-jump"`` (a control step only): the passive-joint estimate has moved by more
  than the motion allows since the last reset (the feedback of (28) moved it by more than
  the estimator's ``jump_threshold``): it may have settled on another assembly branch, and
  the torques are computed for that configuration. Until the estimate has converged, or
  ``reset``.
"""

from __future__ import annotations

OK = "ok"
UNREACHABLE = "unreachable"
INVALID = "invalid"
LIMITED = "limited"
CLIPPED = "clipped"
BASELINE = "baseline"
NEAR_SINGULAR = "near-singular"
ESTIMATOR_JUMP = "estimator-jump"
PRELOAD_UNMET = "preload-unmet"
RUNAWAY = "runaway"
CONTACT_UNMET = "contact-unmet"

STATUSES: tuple[str, ...] = (OK, UNREACHABLE, INVALID, LIMITED, CLIPPED, BASELINE, NEAR_SINGULAR, ESTIMATOR_JUMP,
                             PRELOAD_UNMET, RUNAWAY, CONTACT_UNMET)
"""Every status; the compiled kernels report the index of one (:data:`CODE`)."""

CODE: dict[str, int] = {name: i for i, name in enumerate(STATUSES)}
CODE_OK, CODE_UNREACHABLE, CODE_INVALID = CODE[OK], CODE[UNREACHABLE], CODE[INVALID]
CODE_NEAR_SINGULAR, CODE_ESTIMATOR_JUMP = CODE[NEAR_SINGULAR], CODE[ESTIMATOR_JUMP]
