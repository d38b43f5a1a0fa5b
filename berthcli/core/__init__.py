"""Pure numerics of berth: model right-hand sides, integrators, metrics and fits. No I/O."""
