"""The links and references of README.md and docs/*.md lead somewhere inside the repository.

What is checked, in every page:
- Markdown links and images ``[text](target)``, reference definitions ``[id]: target``, autolinks
  ``<https://...>`` and HTML ``href`` / ``src``: a relative target must be a file or folder of the
  repository, and a ``#anchor`` a heading of the page it points to (GitHub's heading ids); an
  absolute path, a path that leaves the repository and any scheme but http(s) are refused.
  Web addresses are not fetched.
- Repository paths named in the text, e.g. ``docs/model.md`` or ``tests/test_inspect.py``
  (the pages name files this way more than they link them): they must exist.
- Python modules of the workspace named in the text, e.g. ``python -m ttbi_studies.sweep`` or
  ``ttbi_studies.store.read_table``: the module must exist under ros2_ws/src, and a name after
  it must be defined at its top level.
Fenced code and inline code are skipped for the Markdown links, not for the named paths and
modules (commands are written as code).
"""

from __future__ import annotations

import ast
import re
import unicodedata
from functools import lru_cache
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "ros2_ws" / "src"
PAGES = [REPO / "README.md"] + sorted((REPO / "docs").glob("*.md"))

FENCE = re.compile(r"^\s*(```|~~~)")
INLINE_CODE = re.compile(r"`[^`]*`")
MD_LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(\s*<?([^)\s>]*)>?(?:\s+[\"'(][^)]*)?\)")
REF_DEF = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$")
AUTOLINK = re.compile(r"<([A-Za-z][A-Za-z0-9+.-]*:[^>\s]*)>")
HTML_ATTR = re.compile(r"""\b(?:href|src)\s*=\s*["']([^"']*)["']""", re.I)
SCHEME = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]*):")
# A path of the repository named in the text: starts with one of its tracked top folders.
REPO_PATH = re.compile(r"(?<![\w./-])((?:docs|tests|scripts|ros2_ws|foxglove|\.ci)/[\w./-]*)")
ROOT_FILE = re.compile(r"(?<![\w./-])((?:README|BENCHMARKS[\w-]*)\.md|requirements\.txt)\b")
MODULE = re.compile(r"(?<![\w./-])(ttbi_[a-z_]+(?:\.[A-Za-z_][A-Za-z0-9_]*)+)(?![\w-])")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


def _text_lines(text: str):
    """(line number, line, inside a fenced code block) of a Markdown text."""
    fenced = False
    for number, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            yield number, line, True
            continue
        yield number, line, fenced


def heading_anchor(heading: str) -> str:
    """GitHub's id of a heading: Markdown marks and punctuation dropped, lower case, spaces to '-'."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)        # a link in a heading: its text
    text = text.replace("`", "").replace("*", "")
    text = "".join(c for c in text.lower()
                   if c in " -_" or unicodedata.category(c)[0] in "LNM")
    return text.replace(" ", "-")


@lru_cache(maxsize=None)
def anchors(page: Path) -> frozenset:
    """Every heading id of a Markdown page, duplicates numbered as GitHub does (-1, -2, ...)."""
    seen: dict = {}
    out = set()
    for _, line, fenced in _text_lines(page.read_text(encoding="utf-8")):
        m = None if fenced else HEADING.match(line)
        if not m:
            continue
        anchor = heading_anchor(m.group(2))
        count = seen.get(anchor, 0)
        seen[anchor] = count + 1
        out.add(anchor if count == 0 else f"{anchor}-{count}")
    return frozenset(out)


def link_targets(text: str):
    """(line number, target) of every Markdown / HTML link of a page, code excluded."""
    for number, line, fenced in _text_lines(text):
        if fenced:
            continue
        plain = INLINE_CODE.sub("", line)
        for pattern in (MD_LINK, AUTOLINK, HTML_ATTR):
            for m in pattern.finditer(plain):
                yield number, m.group(1)
        m = REF_DEF.match(plain)
        if m:
            yield number, m.group(1)


def link_problem(page: Path, target: str, repo: Path = REPO) -> str | None:
    """What is wrong with the link ``target`` of ``page``, or None."""
    scheme = SCHEME.match(target)
    if scheme:
        if scheme.group(1).lower() in ("http", "https"):
            return None
        return f"{target}: a link to something outside the repository (only http(s) addresses may be)"
    path_part, _, anchor = target.partition("#")
    if not path_part:
        if not anchor:
            return "an empty link"
        return None if anchor in anchors(page) else f"{target}: no heading with that id in {page.name}"
    if path_part.startswith("/"):
        return f"{target}: an absolute path; link relative to the page, inside the repository"
    resolved = (page.parent / path_part).resolve()
    if resolved != repo and repo not in resolved.parents:
        return f"{target}: outside the repository"
    if not resolved.exists():
        return f"{target}: no such file or folder"
    if anchor and resolved.suffix == ".md" and anchor not in anchors(resolved):
        return f"{target}: no heading with the id '{anchor}' in {path_part}"
    return None


def path_problem(mention: str, repo: Path = REPO) -> str | None:
    """What is wrong with a repository path named in the text, or None."""
    path = mention.rstrip(".")
    if "<" in path or "*" in path:
        return None
    return None if (repo / path).exists() else f"{path}: no such file or folder in the repository"


@lru_cache(maxsize=None)
def top_level_names(module_file: Path) -> frozenset:
    """Names a module defines or imports at its top level."""
    names = set()
    body = list(ast.parse(module_file.read_text(encoding="utf-8")).body)
    while body:
        node = body.pop(0)
        if isinstance(node, (ast.If, ast.Try)):                 # names defined under a top-level if / try
            body += node.body + node.orelse + getattr(node, "finalbody", []) + \
                [n for h in getattr(node, "handlers", []) for n in h.body]
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for target in (node.targets if isinstance(node, ast.Assign) else [node.target]):
                names |= {n.id for n in ast.walk(target) if isinstance(n, ast.Name)}
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
    return frozenset(names)


def module_problem(mention: str, src: Path = SRC) -> str | None:
    """What is wrong with a dotted name ``pkg.module[.name]`` of a workspace package, or None.

    Names whose first part is no package of the workspace (e.g. a file name) are not checked."""
    parts = mention.split(".")
    package_dir = src / parts[0] / parts[0]
    if parts[0] == "ttbi_interfaces":
        kinds = {"msg": ".msg", "srv": ".srv"}
        if len(parts) == 3 and parts[1] in kinds:
            path = src / parts[0] / parts[1] / (parts[2] + kinds[parts[1]])
            return None if path.is_file() else f"{mention}: no interface {path.relative_to(src)}"
        return None
    if not package_dir.is_dir():
        return None
    where = package_dir
    for i, part in enumerate(parts[1:], 1):
        if (where / part).is_dir():
            where = where / part
            continue
        module_file = where / f"{part}.py"
        if not module_file.is_file():
            init = where / "__init__.py"
            if init.is_file() and part in top_level_names(init):    # a name the package itself defines
                return None
            return f"{mention}: no module {'.'.join(parts[:i + 1])} in ros2_ws/src/{parts[0]}"
        rest = parts[i + 1:]
        if rest and rest[0] not in top_level_names(module_file):
            return f"{mention}: {'.'.join(parts[:i + 1])} defines no {rest[0]}"
        return None
    return None


def page_problems(page: Path) -> list:
    text = page.read_text(encoding="utf-8")
    where = page.relative_to(REPO)
    problems = [f"{where}:{n}: {p}" for n, target in link_targets(text) if (p := link_problem(page, target))]
    for number, line, _ in _text_lines(text):
        for pattern, check in ((REPO_PATH, path_problem), (ROOT_FILE, path_problem), (MODULE, module_problem)):
            for m in pattern.finditer(line):
                problem = check(m.group(1))
                if problem:
                    problems.append(f"{where}:{number}: {problem}")
    return problems


@pytest.mark.parametrize("doc", PAGES, ids=[str(p.relative_to(REPO)) for p in PAGES])
def test_links_and_named_paths_of_the_page_exist(doc):
    problems = page_problems(doc)
    assert not problems, "\n".join(problems)


def test_pages_are_found():
    names = {p.name for p in PAGES}
    assert {"README.md", "design.md", "verification.md", "studies.md"} <= names


# --- the checker itself, on pages written here --------------------------------------------------

def test_checker_accepts_good_links_and_names_each_bad_one(tmp_path):
    repo = tmp_path / "repo"
    (repo / "docs").mkdir(parents=True)
    twice = "## Ballast shear: `on_deck` (m)\n\n"
    (repo / "docs" / "other.md").write_text("# Other page\n\n" + twice + twice)
    page = repo / "docs" / "page.md"
    page.write_text("# The page\n")
    good = ["other.md", "other.md#other-page", "other.md#ballast-shear-on_deck-m", "other.md#ballast-shear-on_deck-m-1",
            "#the-page", "../docs", "https://doi.org/10.1177/10775463241232024", "http://127.0.0.1:8765/"]
    assert [link_problem(page, t, repo) for t in good] == [None] * len(good)
    bad = {"missing.md": "no such file", "other.md#no-such-heading": "no heading", "#nowhere": "no heading",
           "../../outside.md": "outside the repository", "/etc/passwd": "absolute path",
           "file:///etc/passwd": "outside the repository", "mailto:someone@example.org": "outside the repository",
           "other.md#ballast-shear-on_deck-m-2": "no heading"}
    for target, why in bad.items():
        problem = link_problem(page, target, repo)
        assert problem is not None and why in problem, (target, problem)


def test_checker_finds_links_outside_code_only():
    text = ("A [link](docs/a.md) and ![image](b.png \"title\") and <https://example.org/x>.\n"
            "`[not a link](c.md)` in code\n```\n[nor this](d.md)\n```\n"
            '<a href="e.md">e</a>\n[ref]: f.md "a title"\n')
    assert [t for _, t in link_targets(text)] == ["docs/a.md", "b.png", "https://example.org/x", "e.md", "f.md"]


def test_checker_names_missing_paths_and_modules():
    assert path_problem("docs/verification.md.") is None and path_problem("tests/") is None
    assert "no such file" in path_problem("docs/no_such_page.md")
    assert module_problem("ttbi_studies.sweep") is None
    assert module_problem("ttbi_studies.store.read_table") is None
    assert module_problem("ttbi_interfaces.msg.WheelRailForces") is None
    assert module_problem("ttbi_dashboard.dashboard_command") is None       # defined in the package's __init__
    assert module_problem("ttbi_accelerometers.json") is None               # a file name, not a package
    assert "no module ttbi_studies.no_such_module" in module_problem("ttbi_studies.no_such_module")
    assert "defines no no_such_function" in module_problem("ttbi_studies.store.no_such_function")
    assert "no interface" in module_problem("ttbi_interfaces.msg.NoSuchMessage")
    found = [m.group(1) for m in MODULE.finditer("python -m ttbi_studies.sweep, ttbi_accelerometers.json and "
                                                 "ttbi_bridge.bridge_modes.second_moment_for_period_m4.")]
    assert found == ["ttbi_studies.sweep", "ttbi_accelerometers.json",
                     "ttbi_bridge.bridge_modes.second_moment_for_period_m4"]
