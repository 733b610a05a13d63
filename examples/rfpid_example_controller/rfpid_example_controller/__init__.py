"""An RFPID controller plug-in outside the RFPID tree: ``pd_ff`` (see :mod:`.pd_ff`)."""
