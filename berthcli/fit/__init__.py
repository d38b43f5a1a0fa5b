"""Fits of model parameters to traces: the clamp contact law (eqs. 10–12), the PSO calibration
of the arm (Section 4), the metrics they are judged by, and the numerical differentiation and
unit-consistency checks the importer relies on. Pure functions over arrays; no file I/O."""
