"""The documentation site: its code runs as written, and it builds.

* Every fenced block of the tutorials (docs/tutorials/*.md) runs: a page's ```python blocks in order
  in one namespace (a page is one script), in a temporary folder; each line of a ```bash block is a
  command run there with status 0, ``tethercontrol ...`` as ``python -m tethercontrol.cli ...`` and
  ``python ...`` with this interpreter, on the repository's code (examples/ is linked into the
  folder). Blocks that pages include from README.md (``--8<--``) run in tests/test_readme.py and CI.
* The command line reference is generated from the argument parser (docs/hooks/cli_reference.py):
  every subcommand, flag and exit status appears in it.
* The recorded output of examples/reproduce_tables.py is current (Table 4); the API reference's
  top page lists every name of ``tethercontrol``.
* ``mkdocs build --strict`` passes (skipped where mkdocs is not installed: ``pip install ".[docs]"``).
"""

import importlib.util
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import matplotlib
import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
TUTORIALS = sorted((DOCS / "tutorials").glob("*.md"))
FENCE = re.compile(r"^```(\w*)\n(.*?)^```$", flags=re.MULTILINE | re.DOTALL)
RUNNABLE = ("python", "bash")


def _blocks(page: Path) -> list[tuple[str, str]]:
    return FENCE.findall(page.read_text(encoding="utf-8"))


def _environment() -> dict[str, str]:
    """The repository's code first, whatever copy of the package is installed."""
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    return {**os.environ, "PYTHONPATH": path}


def _command(line: str) -> list[str]:
    words = shlex.split(line)
    if words[0] == "tethercontrol":
        return [sys.executable, "-m", "tethercontrol.cli", *words[1:]]
    if words[0] == "python":
        return [sys.executable, *words[1:]]
    raise AssertionError(f"a tutorial command runs tethercontrol or python (got {line!r})")


def test_every_tutorial_block_is_runnable():
    assert len(TUTORIALS) >= 5
    for page in TUTORIALS:
        languages = [language for language, _ in _blocks(page)]
        assert "python" in languages, f"{page.name} has no python block"
        unknown = sorted(set(languages) - set(RUNNABLE))
        assert not unknown, f"{page.name}: blocks in {unknown} are not run by this test; use {RUNNABLE}"


@pytest.mark.parametrize("page", TUTORIALS, ids=[page.stem for page in TUTORIALS])
def test_tutorial_runs(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    backend = matplotlib.get_backend()
    namespace = {"__name__": "__tutorial__"}
    for number, (language, code) in enumerate(_blocks(page), start=1):
        where = f"{page.relative_to(ROOT)} block {number}"
        if language == "python":
            exec(compile(code, where, "exec"), namespace)
            continue
        for line in filter(None, (line.strip() for line in code.splitlines())):
            done = subprocess.run(_command(line), cwd=tmp_path, env=_environment(), capture_output=True, text=True, timeout=300)
            assert done.returncode == 0, f"{where}: {line} exited {done.returncode}\n{done.stderr}"
    assert matplotlib.get_backend() == backend  # the tutorials' plots leave the backend alone
    matplotlib.pyplot.close("all")


def _comparable(text: str) -> list[str]:
    """Output lines without timings, with signed zeros unsigned (-0.000 and 0.000 are one rounding
    of a round-off value) and whitespace collapsed (the sign's column)."""
    text = re.sub(r"\([0-9.]+ s[^)]*\)", "", text)
    text = re.sub(r"[+-](0\.0+)(?![0-9])", r"\1", text)
    return [" ".join(line.split()) for line in text.strip().splitlines()]


def test_recorded_table_4_is_what_the_script_prints():
    """docs/reproduce_tables.txt, the record the validation report and the tables tutorial cite, is
    current: its Table 4 is what examples/reproduce_tables.py prints now (the other tables build
    21-body models and take a minute)."""
    command = [sys.executable, "examples/reproduce_tables.py", "--tables", "4"]
    done = subprocess.run(command, cwd=ROOT, env=_environment(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    recorded = (DOCS / "reproduce_tables.txt").read_text(encoding="utf-8").split("Table 4:", 1)[1]
    assert _comparable(done.stdout.split("Table 4:", 1)[1]) == _comparable(recorded)


def test_api_reference_lists_every_top_level_name():
    import tethercontrol as tc

    page = (DOCS / "api" / "index.md").read_text(encoding="utf-8")
    missing = [name for name in [*tc.__all__, "controllers"] if f"`tc.{name}`" not in page]
    assert not missing, f"docs/api/index.md does not list {missing}"


def _cli_reference_hook():
    spec = importlib.util.spec_from_file_location("cli_reference", DOCS / "hooks" / "cli_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_cli_reference_covers_every_subcommand_flag_and_exit_status():
    from tethercontrol import cli

    hook = _cli_reference_hook()
    text = hook.cli_reference()
    parser = cli.build_parser()
    subcommands = hook._subcommands(parser)
    assert {"info", "equilibrium", "modes", "simulate", "linearize", "design", "optimize-deployment"} <= set(subcommands)
    for name, sub in subcommands.items():
        section = text.split(f"\n## {name}\n", 1)[1].split("\n## ", 1)[0]
        for action in sub._actions:
            for flag in action.option_strings:
                assert flag in section, f"{name} {flag} missing from the command line reference"
    statuses = hook.exit_statuses(cli.EXIT_STATUSES)
    assert [code for code, _ in statuses] == [0, cli.EXIT_FAILED, cli.EXIT_BAD_INPUT, cli.EXIT_SLACK, cli.EXIT_BELOW_SURFACE]
    for code, meaning in statuses:
        assert f"| {code} | {meaning} |" in text


def test_site_builds_strict(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings_handlers.python")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        env={**_environment(), "NO_MKDOCS_2_WARNING": "1"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-4000:]
    site = tmp_path / "site"
    for page in ("index.html", "cli/index.html", "tutorials/lqr/index.html", "api/controllers/index.html"):
        assert (site / page).is_file(), page
    # The site stands alone: no page links to or loads anything from outside it (fonts, scripts).
    for page in site.rglob("*.html"):
        text = page.read_text(encoding="utf-8")
        assert not re.search(r"(href|src)=\"(https?:)?//", text), page
        # nor names a file beside the checkout (an absolute path into the folder that holds it)
        assert f"{ROOT.parent}/" not in text.replace(f"{ROOT}/", ""), page
