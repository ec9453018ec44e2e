"""What people look at: ``demo`` (one throw with plots and frames) and ``figures`` (the
paper's Fig. 2)."""
