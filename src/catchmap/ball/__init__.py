"""The ball: ``throw`` (a sampled flight), ``flight`` (gravity, drag, Magnus; RK4),
``scenarios`` (seeded throws of the paper's scenario), ``throw_file`` (CSV files) and
``mocap`` (real recordings, placed in the scene)."""
