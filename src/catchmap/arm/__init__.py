"""The arm: the WAM 4-DOF and its hand from ``models/wam4.urdf``.

``robot`` (Pinocchio: catch point, Jacobians, inverse dynamics, limits), ``profiles`` (the
limit profiles ``highspeed`` and ``stock``), ``symbolic`` (the same kinematics and RNEA as
CasADi expressions), ``newton`` (the one Newton solver).
"""
