"""Figures of runs: matplotlib on the Agg backend (:mod:`.backend`), the time-series plots of
one or several runs (:mod:`.runs`) and the replay animation of a report (:mod:`.replay`)."""
