"""Catching measured in simulation: ``episode`` (one throw end to end), ``monitor`` (what
is measured each step and how a throw is judged), ``cage`` (the hand's cage and closure,
measured), ``record`` (what is kept of a throw), ``campaign`` (many throws over worker
processes or Ray, streamed as they finish, resumable, traces), ``stats`` (success
intervals, errors)."""
