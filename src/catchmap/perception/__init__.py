"""Seeing the ball, at up to 1 kHz, from images alone: ``camera`` (pinhole model),
``image`` (image formation: with its compiled form in ``exposure``, the one place that
reads the true ball), ``detector`` (acquisition, self-window tracking, reacquisition),
``triangulation``, ``stereo`` (the two cameras of the scene, latency, lost frames),
``exposure`` (one stereo exposure's camera work in one compiled call, bit for bit the
Python path's), ``estimator`` (a drag-aware EKF with the nominal ball) and ``pipeline``
(what the controller is given: the estimate, or with ideal vision the simulation's
truth)."""
