"""The DATA kinds a PCD file may have, apart from the reader: the CLI offers them as choices
without loading the reader and the validation library under it (a tenth of a second at start)."""

PCD_ENCODINGS: tuple[str, ...] = ("ascii", "binary", "binary_compressed")
