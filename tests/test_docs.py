"""The docs agree with the tree and with themselves.

Every path, module, function and option that ``docs/``, the README, the
package's docstrings and comments and the examples name exists (read from the
tree as it is: a moved module or a renamed option fails here, not in a
reader's hands); every command's options are in ``docs/usage.md``; nothing
cites a file outside the repository; the overview links every page; the
README quotes the benchmarks' current figures.
"""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

import pytest

from tests.common import ROOT

#: What the check reads: the pages, the README, the package's modules and the examples.
PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
MODULES = sorted((ROOT / "graspscan").rglob("*.py"))
EXAMPLES = sorted((ROOT / "examples").glob("*.py")) + sorted((ROOT / "examples").glob("*.sh"))

#: Top-level folders and files of the repository a path may start with.
TOP = ("graspscan/", "tests/", "examples/", "docs/", "meshes/", ".ci/")
TOP_FILES = ("README.md", "mkdocs.yml", "pyproject.toml", "setup.py")

#: Tools whose options a command line may show (theirs, not graspscan's).
OTHER_TOOLS = ("pytest", "pip", "mkdocs", "git", "time", "taskset", "timeout", "python3", "venv", "bash", "pyenv",
               "duckdb", "nice", "ulimit", "dask", "NO_MKDOCS_2_WARNING", "mujoco.viewer")

PATH = re.compile(r"(?<![\w./-])((?:graspscan|tests|examples|docs|meshes|\.ci)/[\w./*=-]*[\w/*])(::[\w\[\]-]+)?")
PACKAGE_RELATIVE = re.compile(r"(?<![\w./-])((?:[a-z_]+/)+[a-z_]+\.py)\b")
CONTINUED_TEST = re.compile(r"(?<![\w/.])`::(\w+)")
MARKDOWN_FILE = re.compile(r"(?<![\w.-])([\w./-]*?)([\w-]+\.md)\b")
DOTTED = re.compile(r"(?<![\w.])graspscan(?:\.[A-Za-z_]\w*)+")  # not inside a file name (box.graspscan.sim.parquet)
OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
#: Single back quotes in Markdown, double in reStructuredText docstrings.
CODE_SPAN = {".md": re.compile(r"(?<!`)`([^`\n]+)`(?!`)"), ".py": re.compile(r"``([^`\n]+)``")}
IDENTIFIER = re.compile(r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*")


def text_of(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def where(path: Path, text: str, index: int) -> str:
    return f"{path.relative_to(ROOT)}:{text.count(chr(10), 0, index) + 1}"


# --------------------------------------------------------------------------
# what exists


@cache
def words_of_the_code() -> frozenset[str]:
    """Every identifier-like word of the package, the examples and the tests (names, strings, columns), but this file."""
    words = set()
    tests = [path for path in sorted((ROOT / "tests").rglob("*.py")) if path != Path(__file__)]
    for path in [*MODULES, *EXAMPLES, *tests, ROOT / "pyproject.toml"]:
        words.update(re.findall(r"\w+", text_of(path)))
    return frozenset(words)


@cache
def package_names() -> frozenset[str]:
    """The last component of every graspscan module and subpackage (``chunks``, ``exact``, ...)."""
    names = set()
    for path in MODULES:
        parts = path.relative_to(ROOT).with_suffix("").parts
        names.update(part for part in parts if part != "__init__")
    return frozenset(names)


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@cache
def module_file(dotted: str) -> Path | None:
    """The file of graspscan module ``dotted``, or None."""
    base = ROOT / Path(*dotted.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return next(base.parent.glob(f"{base.name}.*.so"), None) if base.parent.is_dir() else None  # an extension module


def absolute(module: str, level: int, target: str | None, is_package: bool) -> str:
    """The absolute name of ``from {'.' * level}{target} import ...`` in ``module``."""
    if not level:
        return target or ""
    parts = module.split(".") if is_package else module.split(".")[:-1]
    parts = parts[:len(parts) - (level - 1)]
    return ".".join(parts + ([target] if target else []))


@cache
def symbols(module: str) -> dict:
    """A module's top-level names (also under ``if``/``try``): name -> ("class", node), ("value", node), ("import", dotted)."""
    path = module_file(module)
    found: dict = {}

    def collect(body):
        for node in body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                found[node.name] = ("function", node)
            elif isinstance(node, ast.ClassDef):
                found[node.name] = ("class", node)
            elif isinstance(node, (ast.Assign, ast.AnnAssign)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                for target in targets:
                    for name in ast.walk(target):
                        if isinstance(name, ast.Name):
                            found[name.id] = ("value", node)
            elif isinstance(node, ast.ImportFrom):
                source = absolute(module, node.level, node.module, path.name == "__init__.py")
                for alias in node.names:
                    found[alias.asname or alias.name] = ("import", f"{source}.{alias.name}")
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    found[alias.asname or alias.name.split(".")[0]] = ("import", alias.asname and alias.name or alias.name.split(".")[0])
            elif isinstance(node, (ast.If, ast.Try)):
                collect(node.body)
                collect(getattr(node, "orelse", []))
                for handler in getattr(node, "handlers", []):
                    collect(handler.body)

    if path is not None:
        collect(ast.parse(text_of(path)).body)
    return found


def member(module: str, cls: ast.ClassDef, rest: list[str]) -> bool:
    """``rest`` names a member of class ``cls`` of ``module`` (its body, or a graspscan base class's)."""
    for node in cls.body:
        names = []
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names = [node.name]
        elif isinstance(node, ast.Assign):
            names = [t.id for t in node.targets if isinstance(t, ast.Name)]
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names = [node.target.id]
        if rest[0] in names:
            return len(rest) == 1 or (isinstance(node, ast.ClassDef) and member(module, node, rest[1:]))
    return any(isinstance(base, ast.Name) and resolves(".".join([module, base.id, *rest])) for base in cls.bases)


@cache
def resolves(dotted: str) -> bool:
    """``graspscan.a.b.c`` names a module, or a name in the longest module prefix (read from the source, not imported)."""
    parts = dotted.split(".")
    if parts[0] != "graspscan":
        return True  # another library's: not ours to check
    for cut in range(len(parts), 0, -1):
        module = ".".join(parts[:cut])
        if module_file(module) is not None:
            break
    else:
        return False
    rest = parts[cut:]
    if not rest or module_file(module).suffix == ".so" or rest[0].startswith("__"):
        return True  # a module; an extension module's names; a module's dunder attributes
    entry = symbols(module).get(rest[0])
    if entry is None:
        return (ROOT / Path(*parts)).exists()  # a data folder of the package (graspscan/meshes)
    kind, what = entry
    if kind == "import":
        return resolves(".".join([what, *rest[1:]]))
    if len(rest) == 1:
        return True
    if kind == "class":
        return member(module, what, rest[1:])
    if kind == "value" and isinstance(what.value, ast.Call) and isinstance(what.value.func, ast.Name):
        return resolves(".".join([module, what.value.func.id, *rest[1:]]))  # tol_exact.margin: ExactTolerances's
    return False


def relative_resolves(name: str, module: str) -> bool:
    """A name a module's docstring gives relative to it: to the module, its packages or the package root."""
    parts = module.split(".")
    anchors = [module] + [".".join(parts[:cut]) for cut in range(len(parts) - 1, 0, -1)]
    return any(resolves(f"{anchor}.{name}") for anchor in anchors)


@cache
def commands() -> dict[str, set[str]]:
    """Each graspscan command -> its option names (long and short); ``""`` -> the root's."""
    import typer

    from graspscan.cli import app

    root = typer.main.get_command(app)

    def names(command) -> set[str]:
        found = {"--help", "-h"}
        for param in command.params:
            found.update(getattr(param, "opts", ()), getattr(param, "secondary_opts", ()))
        return {name for name in found if name.startswith("-")}

    return {"": names(root), **{name: names(command) for name, command in root.commands.items()}}


@cache
def example_options(script: str) -> set[str]:
    """The ``--options`` an example script's argparse defines (empty for a script without argparse)."""
    return set(OPTION.findall(text_of(ROOT / "examples" / script))) | {"--help"}


def path_exists(token: str, near: Path) -> bool:
    """A repository path named in ``near``: from the root, from the package, or from ``near``'s folder."""
    token = token.rstrip("/.")
    if "*" in token:
        return any(ROOT.glob(token)) or any((ROOT / token).parent.glob("*"))
    return any((base / token).exists() for base in (ROOT, ROOT / "graspscan", near.parent))


@cache
def defines(test_file: Path, name: str) -> bool:
    return re.search(rf"^\s*(?:async\s+)?(?:def|class) {re.escape(name)}\b", text_of(test_file), flags=re.MULTILINE) is not None


# --------------------------------------------------------------------------
# what the text names


def named_paths(path: Path, text: str) -> list[str]:
    """Repository paths that do not exist, and ``file::test`` node ids (``::test`` alone: of the file before) that do not."""
    problems, test_file = [], None
    events = sorted([*((m.start(), m) for m in PATH.finditer(text)), *((m.start(), m) for m in CONTINUED_TEST.finditer(text))],
                    key=lambda event: event[0])
    for start, match in events:
        if match.re is CONTINUED_TEST:
            if test_file is not None and not defines(test_file, match.group(1)):
                problems.append(f"{where(path, text, start)}: {test_file.relative_to(ROOT)} has no {match.group(1)}")
            continue
        token, test = match.group(1), match.group(2)
        if "." not in Path(token.rstrip("/")).name and not token.endswith("/") and "*" not in token:
            continue  # a word with a slash (an object name, "meshes/box"), not a file
        if not path_exists(token, path):
            problems.append(f"{where(path, text, start)}: no such file {token}")
            test_file = None
            continue
        test_file = ROOT / token if token.startswith("tests/") and token.endswith(".py") else None
        if test and test_file is not None and not defines(test_file, test[2:].split("[")[0]):
            problems.append(f"{where(path, text, start)}: {token} has no {test[2:]}")
    for match in PACKAGE_RELATIVE.finditer(text):
        token = match.group(1)
        if token.split("/")[0] in ("graspscan", "tests", "examples", "docs", "meshes"):
            continue
        if not path_exists(token, path):
            problems.append(f"{where(path, text, match.start())}: no such file {token}")
    return problems


def outside_files(path: Path, text: str) -> list[str]:
    """Citations of files outside the repository: a ``.md`` that is not one of ours, a ``/work/`` path."""
    ours = {p.name for p in (ROOT / "docs").glob("*.md")} | {"README.md"}
    problems = []
    for match in MARKDOWN_FILE.finditer(text):
        folder, name = match.groups()
        before = text[max(0, match.start() - 12):match.start()]
        if "--markdown" in before:
            continue  # bench --markdown F.md writes one
        if name not in ours or folder.strip("./") not in ("", "docs"):
            problems.append(f"{where(path, text, match.start())}: cites {folder}{name}, which is not in the repository")
    for match in re.finditer(r"/work/\S*", text):
        problems.append(f"{where(path, text, match.start())}: cites {match.group(0)}, a path outside the repository")
    return problems


@cache
def string_keys() -> frozenset[str]:
    """Every quoted identifier of the package: metadata keys, column names, option values."""
    return frozenset(key for path in MODULES for key in re.findall(r"[\"']([A-Za-z_]\w*)[\"']", text_of(path)))


@cache
def variables_of(path: Path) -> frozenset[str]:
    """Names a module binds as variables or parameters (``run.best_order``: an attribute of a variable ``run``)."""
    text = text_of(path)
    assigned = re.findall(r"^\s*([A-Za-z_]\w*)\s*(?::[^=\n]+)?=(?!=)", text, flags=re.MULTILINE)
    looped = re.findall(r"\bfor\s+([A-Za-z_]\w*)\s+in\b", text)
    parameters = re.findall(r"[(,]\s*([A-Za-z_]\w*)\s*(?::\s*[\w.\[\]| ]+)?(?==[^=]|,|\))", text)
    return frozenset(assigned + looped + parameters)


@cache
def file_names() -> frozenset[str]:
    tops = [p for top in ("graspscan", "tests", "examples") for p in (ROOT / top).rglob("*")]
    return frozenset(p.name for p in [*tops, *ROOT.iterdir()] if p.is_file())


#: Names of other tools and projects the pages quote in code spans (DexGraspBench's settings: docs/simulate.md;
#: the Shadow hand model's collision geoms: docs/hand.md).
OTHER_NAMES = {"pybullet_data", "parquet_kv_metadata", "simulation_metrics", "max_pene", "trans_thre", "angle_thre",
               "C_ffdistal", "C_thdistal"}


def dotted_names(path: Path, text: str) -> list[str]:
    """``graspscan.x.y`` names that do not import, and code spans naming a graspscan name that does not exist.

    A span ``a.b`` whose ``a`` is a graspscan module is resolved from the
    module that says it (its package, the package root), or from any
    subpackage for a page; one whose ``a`` is a variable of that module, or
    whose parts are both metadata keys (``quality.selection``), is not a name.
    A bare ``snake_case`` or ``CamelCase`` span must be a word of the code.
    """
    problems = []
    for match in DOTTED.finditer(text):
        name = match.group(0)
        if text[match.end():match.end() + 1] == "/" or name.split(".")[-1].isupper():
            continue  # a path, checked as one; a placeholder (graspscan.NAME)
        if not resolves(name):
            problems.append(f"{where(path, text, match.start())}: {name} does not exist")
    module = module_name(path) if path.suffix == ".py" and ROOT / "graspscan" in path.parents else None
    variables = variables_of(path) if path.suffix == ".py" else frozenset()
    for match in CODE_SPAN.get(path.suffix, CODE_SPAN[".py"]).finditer(text):
        span = match.group(1).strip().removesuffix("()")
        if not IDENTIFIER.fullmatch(span) or span.startswith("graspscan."):
            continue
        parts = span.split(".")
        if parts[-1] in ("py", "md", "sh", "yml", "toml"):
            if len(parts) == 2 and parts[-1] == "py" and span not in file_names():
                problems.append(f"{where(path, text, match.start())}: no such file {span}")
            continue
        if len(parts) == 1:
            name = span.strip("_")
            if ("_" in name or re.search(r"[a-z][A-Z]", name)) and span not in words_of_the_code() and span not in OTHER_NAMES:
                problems.append(f"{where(path, text, match.start())}: {span} is named nowhere in the code")
            continue
        first = parts[0]
        known = first in package_names() or (module is not None and resolves(f"{module}.{first}"))
        if not known or first in variables or all(part in string_keys() for part in parts):
            continue  # another library's name, a variable's attribute, a metadata entry
        anchors = ([module] if module else []) + [f"graspscan.{name}" for name in sorted(package_names())]
        if not any(relative_resolves(span, anchor) for anchor in anchors):
            problems.append(f"{where(path, text, match.start())}: {span} does not exist")
    return problems


def logical_lines(text: str):
    """(line number, line) with shell continuations (a line ending in a backslash) joined to the next."""
    pending, start = "", 1
    for number, line in enumerate(text.splitlines(), 1):
        if not pending:
            start = number
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1] + " "
            continue
        yield start, pending + line
        pending = ""
    if pending:
        yield start, pending


def option_names(path: Path, text: str) -> list[str]:
    """``--options`` that no command has, or that the command a line runs does not have.

    In a command line (``graspscan CMD ...``, ``python examples/X.py ...``)
    an option must be that command's; another tool's line (pytest, pip, ...)
    is not checked; in prose an option must be some command's (an example
    script's own docstring may also name its own options).
    """
    known = commands()
    every = set().union(*known.values())
    if path.parent == ROOT / "examples" and path.suffix == ".py":
        every = every | example_options(path.name)
    problems = []
    for number, line in logical_lines(text):
        if re.search(r"\b(pytest|pip|mkdocs|git|dask)\b", line) and "graspscan " not in line:
            continue  # another tool's options, in prose or on its command line
        for piece in re.split(r"\|\||&&|;|`|\|(?=\s)", line):
            owner = None  # None: prose, any graspscan option; a set: that command's; "skip": another tool's
            in_prose = False  # the owner is a command word of prose ("the quality stage ... enumerate --quality")
            for token in piece.split():
                token = token.strip("\"'()[],:")
                script = re.fullmatch(r"(?:\S*/)?examples/(\w+\.py)", token)
                if script:
                    owner = example_options(script.group(1))
                elif token == "graspscan" or token.endswith("/graspscan"):
                    owner = known[""]
                elif token in known and token and (owner is known[""] or owner is None or in_prose):
                    in_prose = owner is None or in_prose
                    owner = known[token] | known[""]  # graspscan CMD, or `CMD --option` in prose (its last command word)
                elif token.split("/")[-1] in OTHER_TOOLS:
                    owner = "skip"
                for option in OPTION.findall(token):
                    allowed = every if owner is None else owner
                    if allowed != "skip" and option not in allowed and not token.endswith("*"):
                        problems.append(f"{path.relative_to(ROOT)}:{number}: {option} is not an option of "
                                        + ("any command" if owner is None else "the command this line runs"))
    return problems


# --------------------------------------------------------------------------
# the tests


def sources() -> list[Path]:
    return [*PAGES, *MODULES, *EXAMPLES]


@pytest.mark.parametrize("check", [named_paths, outside_files, dotted_names, option_names], ids=lambda c: c.__name__)
def test_what_the_docs_and_docstrings_name_exists(check):
    """Regression: method.md described a vectorized filter and a ``paper_force_test`` that did not exist, four cited
    test files did not exist, twelve modules cited design.md, and usage.md lacked five options."""
    problems = [problem for path in sources() for problem in check(path, text_of(path))]
    assert problems == [], "\n".join(problems)


def test_the_checks_find_what_does_not_exist():
    """Each check, on a page that names things that are not there (and a docstring's relative names)."""
    page = ROOT / "docs" / "usage.md"  # where the text stands, for its line numbers and relative paths
    text = "\n".join([
        "`tests/no_such_test.py`, `tests/exact/test_certificates.py::test_no_such_test`, `::test_nor_this`",
        "`graspscan.exact.stage.no_such_name` and `chunks.no_such_kernel`; `paper_force_test`",
        "graspscan enumerate box.stl --no-such-option; `check --robust`",
        "as design.md says, and /work/shared/notes.md",
        "not names: box.all.graspscan.sim.parquet, the quality stage of enumerate --quality, python -m mujoco.viewer --mjcf=F",
    ])
    found = {check.__name__: check(page, text) for check in (named_paths, outside_files, dotted_names, option_names)}
    assert [p.split(": ", 1)[1] for p in found["named_paths"]] == [
        "no such file tests/no_such_test.py", "tests/exact/test_certificates.py has no test_no_such_test",
        "tests/exact/test_certificates.py has no test_nor_this"]
    assert len(found["outside_files"]) == 3  # design.md, notes.md, the /work/ path
    assert [p.split(": ", 1)[1] for p in found["dotted_names"]] == [
        "graspscan.exact.stage.no_such_name does not exist", "chunks.no_such_kernel does not exist",
        "paper_force_test is named nowhere in the code"]
    assert [p.split(": ", 1)[1] for p in found["option_names"]] == [
        "--no-such-option is not an option of the command this line runs", "--robust is not an option of the command this line runs"]
    module = ROOT / "graspscan" / "filter" / "reasons.py"
    assert dotted_names(module, "``chunks.filter_grasps`` ``tol_filter.sign`` ``chunks.nothing``") == [
        "graspscan/filter/reasons.py:1: chunks.nothing does not exist"]


def usage_sections() -> dict[str, str]:
    """``docs/usage.md``'s ``## COMMAND`` sections: command -> its text."""
    text = text_of(ROOT / "docs" / "usage.md")
    parts = re.split(r"^## ", text, flags=re.MULTILINE)
    return {part.split("\n", 1)[0].strip(): part for part in parts[1:]}


def test_usage_gives_every_option_of_every_command_in_its_section():
    sections = usage_sections()
    missing = []
    for command, options in commands().items():
        if not command:
            continue
        section = sections.get(command)
        if section is None:
            missing.append(f"{command}: no section")
            continue
        from graspscan.cli import app
        import typer

        for param in typer.main.get_command(app).commands[command].params:
            if getattr(param, "hidden", False):
                continue  # an old name kept to refuse it in one line
            names = [n for n in (*getattr(param, "opts", ()), *getattr(param, "secondary_opts", ())) if n.startswith("-")]
            if names and not any(re.search(rf"(?<![\w-]){re.escape(n)}(?![\w-])", section) for n in names):
                missing.append(f"{command}: {names[0]}")
    root = commands()[""] - {"--help", "-h"}
    usage = text_of(ROOT / "docs" / "usage.md")
    missing += [f"graspscan {name}" for name in sorted(root) if name.startswith("--") and name not in usage]
    assert missing == [], missing


def unnamed_columns(columns: list[str], text: str) -> list[str]:
    """The columns ``text`` does not name; a run of numbered ones (``c0_x .. c3_z``) is named by its first and last."""
    groups: dict[str, list[str]] = {}
    for column in columns:
        numbered = re.fullmatch(r"([a-z]+)\d_[xyz]", column)
        groups.setdefault(numbered.group(1) if numbered else column, []).append(column)
    named = [name for group in groups.values() for name in dict.fromkeys([group[0], group[-1]])]
    return [name for name in named if not re.search(rf"(?<![\w-]){re.escape(name)}(?![\w-])", text)]


def test_usage_names_every_count_and_every_export_column():
    """The counts a run records are in usage.md's Output files, the columns export writes in its export section,
    simulate's columns on the simulation page."""
    from dataclasses import fields

    from graspscan.analysis.export import export_columns
    from graspscan.record import Counts
    from graspscan.sim.columns import SIM_COLUMNS

    sections = usage_sections()
    assert unnamed_columns([field.name for field in fields(Counts)], sections["Output files"]) == []
    assert unnamed_columns(["i", "j", "k", "l", *export_columns(), "margin"], sections["export"]) == []
    assert unnamed_columns(list(SIM_COLUMNS), text_of(ROOT / "docs" / "simulate.md")) == []
    assert unnamed_columns(["p0_x", "p1_x", "p3_z", "span"], "`p0_x, ..., p3_z`") == ["span"]  # the check finds one


def test_the_overview_links_every_page_of_the_site():
    """Regression: docs/index.md did not link the reachability, ranking and datasets pages."""
    pages = re.findall(r"^\s*- [^:]+: (\S+\.md)\s*$", (ROOT / "mkdocs.yml").read_text(), flags=re.MULTILINE)
    overview = (ROOT / "docs" / "index.md").read_text()
    assert {"reachability.md", "ranking.md", "datasets.md"} <= set(pages)
    missing = [page for page in pages if page != "index.md" and f"]({page}" not in overview]
    assert missing == []


def test_the_readme_quotes_the_quality_figures_the_benchmarks_give_as_current():
    """Regression: the README said 14.3 s and 3.2 s for the runs benchmarks.md measured at 13.5 s and 3.44 s."""
    readme = (ROOT / "README.md").read_text()
    benchmarks = (ROOT / "docs" / "benchmarks.md").read_text()
    current = benchmarks[benchmarks.index("## Datasets, fingertips and ranking on a quiet machine"):]
    quoted = re.findall(r"^graspscan quality box\.parquet .*: ([\d.]+) s$", readme, flags=re.MULTILINE)
    assert len(quoted) == 2
    for seconds in quoted:
        assert f"3,558 grasps in {seconds} s" in current, seconds
