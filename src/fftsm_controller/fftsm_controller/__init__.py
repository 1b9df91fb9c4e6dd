"""fftsm_controller package."""
