"""Reading a fit: `diagnostics` (convergence), `summary` (per-person means and intervals,
new people from the population) and `compare` (LOO, prior → posterior shift, self-reports)."""
