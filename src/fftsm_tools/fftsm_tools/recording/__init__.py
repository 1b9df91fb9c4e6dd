"""Recording runs as rosbag2 bags (docs/recording.md): the recorder node
(:mod:`~fftsm_tools.recording.recorder`), the bag writer and the type store
(:mod:`~fftsm_tools.recording.bag`), what a bag says of its run
(:mod:`~fftsm_tools.recording.description`), /tf added after a run
(:mod:`~fftsm_tools.recording.tf`, through :mod:`~fftsm_tools.recording.mcap_splice`) and a
killed recorder's bag rebuilt (:mod:`~fftsm_tools.recording.repair`)."""
