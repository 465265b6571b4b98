"""DUFOMap, a native reference method (C++ in this folder; the spec in :mod:`.plugin`)."""
