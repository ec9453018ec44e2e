"""Offline learning of α* (eq. 11): ``problem`` (build it from traced throws), ``dynamics``
(eq. 12's torque and derivatives at every sample, compiled), ``solve`` (SQP; a result that
says whether it converged), ``report`` (how throws run under α*), ``learn`` (the whole of
``catchmap learn``)."""
