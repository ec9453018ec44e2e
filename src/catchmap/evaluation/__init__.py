"""Catching measured in simulation: ``episode`` (one throw end to end), ``monitor`` (what
is measured each step and how a throw is judged), ``record`` (what is kept of a throw),
``campaign`` (many throws over worker processes), ``stats`` (success intervals, errors)."""
