"""What berth reads and writes: canonical traces and their meta, the importer, scenario and
parameter TOML files (validated into :class:`~berthcli.io.config.Scenario`), unit conversion,
strict number parsing and atomic, owned output folders."""
