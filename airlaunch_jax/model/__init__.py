"""The static model: the scenario's fields, their validation, and the dispersions that sample it."""
