"""The FMI 2.0 co-simulation FMU of the free-running LPM (``berth export fmu``).

``src/``: the model, its fixed-step integrator and the FMI interface in C, written and kept
by the project (the same model as :mod:`berthcli.models.jaws` and the same scheme as
:mod:`berthcli.integrate.fixed`), with ``berth_fmi2.h``, the project's own declaration of the
FMI 2.0 types and functions that ``berth_fmu.c`` implements (written from the standard; no
standard header is vendored). :mod:`berthcli.fmu.export` generates the layout and start-value
headers and modelDescription.xml, and builds the binary with the system C compiler.
"""
