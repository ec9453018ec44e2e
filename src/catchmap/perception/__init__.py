"""Seeing the ball, at 1 kHz: ``camera`` (pinhole model), ``image`` (the ball's image and
its centroid), ``triangulation``, ``stereo`` (the two cameras of the scene, latency, lost
frames), ``estimator`` (a drag-aware EKF) and ``pipeline`` (what the controller is given:
the estimate, or with ideal vision the simulation's truth)."""
