"""Headless runs: the plant and the law in one process, one run (:mod:`.loop`) or many
stepped together over a leading run axis (:mod:`.batch`)."""
