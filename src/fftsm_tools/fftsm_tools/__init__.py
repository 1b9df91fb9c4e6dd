"""fftsm command-line tools: headless runs, paper reproduction, launcher, recorder, reports."""
