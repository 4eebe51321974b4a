"""Compiled (numba) kernels of the hot path, behind the named interface of :mod:`.layout`.

One module per concept: :mod:`.so3` (the SO(3) logarithm and its derivatives, as
Pinocchio's log3 / Jlog3 / Hlog3), :mod:`.linalg` (small dense algebra, Jacobi SVD, the
rank rule), :mod:`.frame_maps` (closure and task residuals, Jacobians, drifts),
:mod:`.dynamics` (constrained forward dynamics, RK4 stages), :mod:`.law` (the estimator
step and the laws), :mod:`.targets`, :mod:`.evaluator` (calls into the compiled
Pinocchio evaluator), :mod:`.step` (a whole control step), :mod:`.plant` (an RK4 period)
and :mod:`.loop` (the sampled-data loop).

They hold no rigid-body dynamics: every kinematic and dynamic quantity comes from
Pinocchio. Profiling the first, plain-numpy implementation showed the Pinocchio calls of a
step at about 5 us and the numpy around them at 300 us (a numpy call on a 2 x 4 matrix
costs 1-6 us of overhead); these kernels do that algebra in one compiled call each.
Compiled once per machine (``cache=True``: the machine code is kept beside the sources).
"""
