"""Offline learning of α* (eq. 11): ``problem`` (build it from traced throws), ``solve``
(SLSQP; a result that says whether it converged), ``report`` (how throws run under α*),
``learn`` (the whole of ``catchmap learn``)."""
