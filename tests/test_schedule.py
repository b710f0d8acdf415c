"""The suite's schedule (tests/conftest.py): the files measured slowest are handed out first,
longest first, and the rest keep their collected order; the names listed are files that exist."""
import os
import pathlib
import re

import conftest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_the_listed_files_exist_once_each():
    names = conftest._LONGEST_FIRST
    assert len(set(names)) == len(names), names
    missing = [n for n in names if not os.path.isfile(os.path.join(ROOT, "tests", n))]
    assert not missing, missing


def test_the_command_hands_out_whole_files_in_the_collected_order():
    with open(os.path.join(ROOT, "pyproject.toml")) as f:
        addopts = re.search(r"^addopts\s*=\s*\"(.*)\"", f.read(), re.MULTILINE).group(1)
    assert "--dist loadfile" in addopts, addopts
    assert "--no-loadscope-reorder" in addopts, addopts


class _Item:
    def __init__(self, file, name):
        self.path = pathlib.Path(ROOT, "tests", file)
        self.name = name

    def __repr__(self):
        return f"{self.path.name}::{self.name}"


def test_listed_files_go_first_in_their_order_and_each_file_stays_whole():
    first, second = conftest._LONGEST_FIRST[0], conftest._LONGEST_FIRST[1]
    items = [_Item("test_zz_unlisted.py", "a"), _Item(second, "b1"), _Item("test_aa_unlisted.py", "c"),
             _Item(first, "d1"), _Item(second, "b2"), _Item(first, "d2")]
    conftest.pytest_collection_modifyitems(None, None, items)
    assert [repr(i) for i in items] == [f"{first}::d1", f"{first}::d2", f"{second}::b1", f"{second}::b2",
                                        "test_zz_unlisted.py::a", "test_aa_unlisted.py::c"]
