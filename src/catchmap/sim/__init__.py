"""The world: ``scene`` (the MuJoCo model compiled from the same URDF, with pedestal, ball,
cameras and actuators), ``simulation`` (stepped at 1 ms with drag and servo limits),
``render`` (offscreen pictures)."""
