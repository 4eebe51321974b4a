"""The docs name what exists: every repository path in backticks in README.md and docs/*.md
is a file or folder of the repository (a glob matches at least one), every relative link
points at a file, and every `projctl COMMAND` named is a subcommand of the parser, with
every `--option` written beside it one that the subcommand has."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from projctl.apps.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
TOP = ("src/", "docs/", "tests/", "benchmarks/", "cpp/", "examples/", ".ci/")


def _paths(text: str) -> set[str]:
    found = set()
    for item in re.findall(r"`([^`\s]+)`", text):
        item = item.split("::")[0].rstrip(".,;:")
        if item.startswith(TOP) and not item.startswith("tests/cpp/build"):
            found.add(item)
    return found


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_every_path_a_page_names_exists(page):
    text = page.read_text()
    missing = [p for p in sorted(_paths(text))
               if not (any(ROOT.glob(p)) if any(c in p for c in "*?[") else (ROOT / p).exists())]
    assert not missing, f"{page.name} names paths that do not exist: {missing}"
    links = re.findall(r"\]\(([^)#:\s]+)(?:#[^)]*)?\)", text)  # relative links, not URLs
    broken = [link for link in links if not (page.parent / link).exists()]
    assert not broken, f"{page.name} links to files that do not exist: {broken}"


def _commands() -> dict[str, set[str]]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {name: {s for a in p._actions for s in a.option_strings} for name, p in sub.choices.items()}


def test_every_command_and_option_a_page_names_exists():
    commands = _commands()
    problems = []
    for page in PAGES:
        # the commands written as code: `projctl NAME ...` (prose that says "projctl" is not one)
        for span in re.findall(r"`([^`\n]+)`", page.read_text()):
            for match in re.finditer(r"(?:^|[\s/])projctl ([a-z][a-z-]+)([^|;&]*)", span):
                name, rest = match.group(1), match.group(2)
                if name not in commands:
                    problems.append(f"{page.name}: `{span}`: projctl {name} is no subcommand")
                    continue
                for option in re.findall(r"(?<![\w-])(--[a-z][a-z-]*)", rest):
                    if option not in commands[name] and option not in ("--help", "--debug", "--version"):
                        problems.append(f"{page.name}: projctl {name} has no option {option}")
    assert not problems, problems


def test_the_readme_table_lists_every_option_of_every_command():
    """The README's command table has a row per subcommand, and each row names every option
    of its subcommand (--quiet and --debug, which every command takes, are said once)."""
    rows: dict[str, set[str]] = {}
    for line in (ROOT / "README.md").read_text().splitlines():
        match = re.match(r"\| `projctl ([a-z][a-z-]*)([^`]*)`", line)
        if match:  # the options of the row's spans that run this command
            spans = [sp for sp in re.findall(r"`([^`]+)`", line) if sp.startswith(f"projctl {match.group(1)}")]
            rows.setdefault(match.group(1), set()).update(re.findall(r"--[a-z][a-z-]*", " ".join(spans)))
    problems = []
    for name, options in _commands().items():
        if name not in rows:
            problems.append(f"no row for projctl {name}")
            continue
        unlisted = sorted(o for o in options if o.startswith("--") and o not in ("--help", "--quiet", "--debug")
                          and o not in rows[name])
        if unlisted:
            problems.append(f"projctl {name}: {unlisted}")
    assert not problems, f"README.md's command table misses: {problems}"

API = ROOT / "docs" / "api"
LIBRARY = ("core", "model", "mechanisms", "control", "simulation", "identification", "testing")


def test_the_api_reference_covers_every_library_module():
    """Every module of the library's layers has its page in the API reference (the
    applications, ``projctl.apps``, are documented by their commands)."""
    import pkgutil

    import projctl

    documented = set(re.findall(r"^\.\. automodule:: (\S+)", "".join(p.read_text() for p in API.glob("*.rst")),
                                re.M))
    modules = {m.name for m in pkgutil.walk_packages(projctl.__path__, "projctl.")
               if m.name.split(".")[1] in LIBRARY}
    missing = sorted(modules - documented)
    assert not missing, f"docs/api has no page for {missing}: add an automodule to its layer's .rst"
    assert {"projctl", "projctl.errors", "projctl._core"} <= documented


def test_the_api_reference_builds_without_a_warning(tmp_path):
    """Sphinx builds docs/api from the docstrings with every warning an error, so that the
    reference cannot rot (the HTML is not committed)."""
    pytest.importorskip("sphinx", reason="the API reference needs Sphinx: pip install -e '.[docs]'")
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-E", "-b", "html", str(API),
                          str(tmp_path / "html")], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, f"the API reference has warnings:\n{run.stderr[-4000:]}"
    page = (tmp_path / "html" / "control.html").read_text()
    assert 'id="projctl.control.laws.TrackingController"' in page  # the docstrings came through
