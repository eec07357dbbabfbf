"""The README's "Use it from C++" and "Use it from Python" examples are the example files, character
for character, so that what the README shows is what the tests build and run. Needs no module."""
import pathlib
import re

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


def first_code_block_after(heading, text):
    """The language and body of the first fenced block after `heading`, which must be in its section."""
    section = text[text.index(heading + "\n") + len(heading):]
    block = re.search(r"^```(\w*)\n(.*?)^```$", section, re.M | re.S)
    assert block, f"no fenced code block after {heading!r}"
    assert not re.search(r"^#+ ", section[:block.start()], re.M), f"the section {heading!r} has no code block"
    return block.group(1), block.group(2)


@pytest.mark.parametrize("heading,language,path", [
    ("### Use it from C++", "cpp", "examples/cpp/compress_example.cpp"),
    ("### Use it from Python", "python", "examples/python/readme_example.py"),
])
def test_the_readme_shows_the_example_file(heading, language, path):
    readme = (REPO / "README.md").read_text()
    assert readme.count(heading + "\n") == 1
    shown_language, shown = first_code_block_after(heading, readme)
    assert shown_language == language
    assert shown == (REPO / path).read_text(), f"README.md {heading!r} differs from {path}: copy the file into it"
    assert len(shown.splitlines()) <= 30


def test_the_readme_sections_are_under_using_the_library():
    readme = (REPO / "README.md").read_text()
    using = readme.index("## Using the library\n")
    following = readme.index("\n## ", using + 1)
    for heading in ("### Use it from C++\n", "### Use it from Python\n"):
        assert using < readme.index(heading) < following
