"""The Python side of the compiled core: the named interface of :mod:`.layout`.

The hot path itself (the evaluation, the estimator step, the laws, the minimum-norm
allocation and its margins, the constrained forward dynamics, the RK4 plant and the
sampled-data loop) is C++ against Pinocchio's C++ API and Eigen (``cpp/``), built into
``projctl._core`` when the package is installed. It holds no rigid-body dynamics of its
own: every kinematic and dynamic quantity comes from Pinocchio.
"""
