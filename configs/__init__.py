"""``unilegs.configs`` (source folder ``configs/``): package data: robot descriptions, training presets (``base.toml``
is the schema), policy layouts and the shipped policy."""
