"""The bundled data: the repository's ``configs/`` and ``reference_data/``, mapped onto the
subpackages ``configs`` and ``reference_data`` of this one by pyproject.toml's package-dir (a
wheel installs them here; an editable install's finder points them at the checkout). Read them
through :func:`berthcli.io.paths.bundled`."""
