"""The FMI 2.0 co-simulation FMU of the free-running LPM (``berth export fmu``).

``src/``: the model, its fixed-step integrator and the FMI interface in C, written and kept
by the project (the same model as :mod:`berthcli.models.jaws` and the same scheme as
:mod:`berthcli.integrate.fixed`); ``fmi2/``: the standard's three headers (2-clause BSD, Modelica
Association; their licence is in each file). :mod:`berthcli.fmu.export` generates the layout
and start-value headers and modelDescription.xml, and builds the binary with the system C
compiler.
"""
