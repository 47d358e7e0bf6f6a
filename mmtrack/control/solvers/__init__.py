"""Solvers of the tracking problem: the condensed LTV QP and the multiple-shooting NMPC, both
behind one ``solve(problem, k, x, u_prev, disturbance)`` call (:mod:`.base`)."""
