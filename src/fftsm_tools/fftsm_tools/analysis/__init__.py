"""What a run's data gives: the metrics (:mod:`.metrics`), how much of a run a bag holds and
which metrics it can then give (:mod:`.coverage`), and the one line a run ends with
(:mod:`.summary`)."""
