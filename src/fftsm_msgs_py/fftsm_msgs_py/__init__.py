"""The interface contract of the fftsm stack: names, QoS, codecs and field meanings."""
