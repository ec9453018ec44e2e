"""The 1 kHz controller: ``types`` (BallState, JointState, Command and the Controller
protocol), ``direct`` (the direct-mapping controller), ``phases`` (follow-through and brake
after the catch), ``servo`` (computed torque + PD, saturated), ``hand`` (closing timing),
``hold_pose`` (a controller that holds a pose)."""
