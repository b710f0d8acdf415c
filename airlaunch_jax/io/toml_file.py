"""Reading a TOML file whose errors are refused by the file's name, in the caller's error class."""
import os
import tomllib


def read_toml(path, error):
    """(parsed dict, the path as shown in messages); a file that is not valid TOML raises
    `error` naming it."""
    shown = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh), shown
    except tomllib.TOMLDecodeError as e:
        raise error(f"{shown}: not valid TOML: {e}") from None
