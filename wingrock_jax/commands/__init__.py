"""Sub-commands of the ``wingrock`` CLI; shared argument helpers in :mod:`.common`."""
