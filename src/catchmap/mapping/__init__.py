"""The direct mapping q_d = f(r_o) (eqs. 4-13): ``spec`` (its structure and the monomial
basis of b), ``linearized`` (l_c of eq. 6), ``mapping`` (l_c⁻¹, the derivatives, eq. 12's
torque: the NumPy/Pinocchio reference), ``start`` (the start correction of α), ``trace``
(q_c along a throw, what the catch requires), ``codegen`` and ``fast`` (the control cycle
as generated C), ``learned`` (α* and its provenance on disk; shipped files in ``data/``)."""
