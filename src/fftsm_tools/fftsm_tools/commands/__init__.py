"""The ``fftsm`` subcommands, one module each (``fftsm_tools.cli`` lists them): argument
parsing, messages and exit codes around the library modules of ``fftsm_tools`` they call."""
