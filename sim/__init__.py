"""helisim: a real-time helicopter flight simulator with a reduced-order rotor model in the loop."""

__version__ = "0.1.0"
