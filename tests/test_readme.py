"""The README is the door, and everything else has one home in docs/: it stays short, carries the two
set-up commands, names every command of the ``rmfac`` parser once (without a synopsis, which only
docs/cli.rst shows, generated from the parser), links only to files that exist, links every page
of the docs, and its Python examples name only objects that exist (under ``rmfac.analysis``, not a
top-level ``analysis``). The docs' own toctree lists every page."""
import ast
import importlib
import os
import re

import pytest
from helpers import resolve_dotted

ROOT = os.path.join(os.path.dirname(__file__), "..")
DOCS = os.path.join(ROOT, "docs")


def _readme():
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as fh:
        return fh.read()


def _blocks(text, lang):
    return re.findall(rf"^```{lang}\n(.*?)^```$", text, re.M | re.S)


def _pages():
    return sorted(f[:-4] for f in os.listdir(DOCS) if f.endswith(".rst"))


def test_readme_is_short():
    lines = _readme().splitlines()
    assert 50 < len(lines) <= 250, f"README.md has {len(lines)} lines (at most 250)"


def test_readme_setup_commands():
    text = _readme()
    setup = text.split("## Set-up on a fresh machine")[1].split("\n## ")[0]
    assert [b.strip() for b in _blocks(setup, "bash")] == [
        "pip install -e . && rmfac reproduce --out out",
        'pip install -e ".[test]" && pytest',
    ]
    assert len(_blocks(text, "bash")) == 2          # no other shell block competes with them


def _commands(capsys):
    """The subcommands, as ``rmfac --help`` lists them (one per line under ``COMMAND``)."""
    from rmfac.cli.commands import main

    with pytest.raises(SystemExit):
        main(["--help"])
    usage = capsys.readouterr().out
    return re.findall(r"^    (\w+)(?:  |$)", usage.split("COMMAND\n", 1)[1], re.M)


def test_readme_lists_every_command_once_without_synopsis(capsys):
    text = _readme()
    listed = re.findall(r"^- `rmfac (\w+)` — \S", text, re.M)
    commands = _commands(capsys)
    assert len(commands) >= 8 and sorted(listed) == sorted(commands)
    # a synopsis shows options in brackets ("[--steps T]"): those belong to docs/cli.rst, from the parser
    assert not re.search(r"\[--[\w-]+", text)


def test_readme_links_exist_and_cover_the_docs():
    text = _readme()
    links = re.findall(r"\]\(([^)]+)\)", text)
    assert links
    for link in links:
        assert not re.match(r"\w+://", link), f"README.md links outside the repository: {link}"
        assert "shared" not in link.split("/"), link
        assert os.path.exists(os.path.join(ROOT, link)), f"README.md links to a missing file: {link}"
    linked = {link[len("docs/"):-4] for link in links if link.startswith("docs/") and link.endswith(".rst")}
    assert linked == set(_pages()) - {"index"}


def test_docs_toctree_lists_every_page():
    with open(os.path.join(DOCS, "index.rst"), encoding="utf-8") as fh:
        index = fh.read()
    body = re.match(r"(?:\n|   .*\n)*", index.split(".. toctree::")[1] + "\n").group(0)
    entries = [e.strip() for e in body.splitlines() if e.strip() and not e.strip().startswith(":")]
    assert sorted(e for e in entries if e != "gallery/index") == sorted(set(_pages()) - {"index"})


def _dotted(node):
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        return ".".join([node.id, *reversed(parts)])
    return None



@pytest.mark.parametrize("index", range(4))
def test_readme_python_examples_name_existing_objects(index):
    blocks = _blocks(_readme(), "python")
    assert len(blocks) == 4                         # python-control, batch, attack, design
    tree = ast.parse(blocks[index])
    names = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                assert alias.name.split(".")[0] != "analysis", "import rmfac.analysis, not analysis"
                importlib.import_module(alias.name)
        elif isinstance(node, ast.ImportFrom):
            assert node.module.split(".")[0] != "analysis", "import from rmfac.analysis, not analysis"
            module = importlib.import_module(node.module)
            for alias in node.names:
                names[alias.asname or alias.name] = getattr(module, alias.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Load):
            dotted = _dotted(node)
            if dotted and dotted.split(".")[0] == "rmfac":
                resolve_dotted(dotted)
    assert names or "rmfac." in blocks[index]
