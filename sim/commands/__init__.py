"""The ``helisim`` verbs: each module parses its arguments and prints; the work is in the library."""
