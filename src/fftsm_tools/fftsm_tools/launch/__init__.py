"""The launcher's library (``fftsm run``, docs/design.md "Run modes"): the nodes' parameter
files from a scenario (:mod:`~fftsm_tools.launch.params`), the launcher's own node that
follows the run (:mod:`~fftsm_tools.launch.progress`), and the start, supervision and stop
of the stack's processes with what follows a run (:mod:`~fftsm_tools.launch.stack`).
``fftsm_tools.commands.run`` is the command line around them."""
