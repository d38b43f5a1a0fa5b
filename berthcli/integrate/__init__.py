"""Numerics only: the one compiled switch/event driver, Dormand–Prince and RK4 steps, the
fixed-step RK4 reference, the implicit methods and the scipy adapter, over the models of
:mod:`berthcli.models` (which this package never changes)."""
