"""The ball: ``params`` (the ball and the air), ``throw`` (a sampled flight with its gust and
deflection), ``flight`` (gravity, drag, Magnus; RK4; a throw's true flight), ``replay``
(a recorded flight as given, interpolated), ``scenarios`` (seeded families of throws),
``throw_file`` (CSV files) and ``mocap`` (real recordings, placed in the scene)."""
