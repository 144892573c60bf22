"""Serial star-tracker plugin (``serial-star-tracker``): the StarAlign line protocol STL/1.

Import-free ``__init__``; its manifest entry is in ``staralign/plugins/plugin.json``;
:mod:`.driver` loads on first use.
The protocol is documented in ``docs/plugins.md`` and implemented in :mod:`.protocol`.
"""
