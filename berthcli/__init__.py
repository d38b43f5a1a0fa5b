"""berth: calibrate and validate a real-time lumped parameter model (LPM) of spacecraft berthing.

Source: Ferrauto et al., "Modelling and real-time simulation of spacecraft berthing", IAC 2025.
"""

__version__ = "0.1.0"
