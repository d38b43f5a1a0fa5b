"""Not code: marks this folder as the package ``berthcli._bundled.reference_data``
(pyproject.toml's package-dir), so that a wheel ships it and an editable install's finder maps
it (setuptools' editable finder does not map a folder without an ``__init__.py``:
pypa/setuptools#4943). Read these files through berthcli.io.paths.bundled("reference_data/...")."""
