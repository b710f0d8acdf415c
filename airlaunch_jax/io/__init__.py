"""Files in and out: scenarios as TOML."""
