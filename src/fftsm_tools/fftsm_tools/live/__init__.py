"""The tools' clients of a running stack: a node of their own for a short call
(:mod:`~fftsm_tools.live.local_node`), parameters read and set (:mod:`~fftsm_tools.live.params`,
``fftsm param``), through the launcher's relay when there is one
(:mod:`~fftsm_tools.live.relay`), the controller's lifecycle (:mod:`~fftsm_tools.live.lifecycle`,
``fftsm lifecycle``) and the Foxglove live view of ``fftsm run --foxglove``
(:mod:`~fftsm_tools.live.view`)."""
