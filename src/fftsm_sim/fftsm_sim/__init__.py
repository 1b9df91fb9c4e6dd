"""fftsm_sim package."""
