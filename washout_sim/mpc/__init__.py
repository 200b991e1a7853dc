"""Model predictive motion cueing (``algorithm = "mpc"`` in the washout TOML)."""
