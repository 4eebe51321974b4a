"""The projection core on a bare Jacobian: P, P1, Q, margins, and the three allocations.

Run: python examples/projection_core.py
"""

import numpy as np

import projctl

# Four coordinates, three actuated; two constraint rows plus a dependent third one.
A = np.array([[0.11, 0.004, 0.115, 0.03], [1.0, 1.0, 1.0, 1.0]])
A = np.vstack([A, A[0] + 2 * A[1]])
proj = projctl.Projection(A, active=[0, 1, 2])
print(proj)
print("rank", proj.rank, "of r =", proj.r, "| d =", proj.d, "| redundancy n - d =", proj.redundancy)
print("Assumption 1:", proj.assumption1, "margin sigma_min(A_p) =", round(proj.assumption1_margin, 4))
print("P idempotent:", np.allclose(proj.P @ proj.P, proj.P), "| Q =", proj.Q.round(4))

tau_par = proj.tangential(np.array([2.0, -1.0, 3.0, 0.5]))
allocations = {}
for method, limit in (("min-norm", None), ("bounded", 1.8), ("min-max", None), ("bounded", 0.5)):
    alloc = allocations[method, limit] = proj.actuator_torque(tau_par, tau_max=limit, method=method)
    print(f"{method:>8} limit {limit}: tau_a = {alloc.tau_a.round(4)}  status {alloc.status}, "
          f"tangential error {alloc.tangential_error:.2e} N m")
