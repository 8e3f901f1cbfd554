"""The documentation site builds in strict mode, and every tutorial runs as written.

Building: ``mkdocs build --strict`` of the repository's ``mkdocs.yml`` (the API reference from the
docstrings by mkdocstrings, BENCHMARKS.md pulled in by the snippets extension), into a temporary
folder; a broken cross-reference, a missing page or a page left out of the nav fails it. Small
sites built from the same configuration show that those failures are real (a reference to an
object that does not exist, a nav entry without its page) and that a good reference resolves.

Running: the pages a reader follows step by step (README.md, docs/getting-started.md,
docs/tutorials/*.md, docs/guide/*.md) are read block by block, in order, each page in a fresh
temporary folder holding a copy of the repository's ``examples/`` (the tutorials are written for
the root of a clone), all of one page's Python in one namespace:

- a fenced block with a ``title="NAME"`` (```` ```toml title="speed.toml" ````) is a file: it is
  written to ``NAME`` in that folder, not run;
- a ``python`` block is run;
- a ``console``, ``bash``, ``sh`` or ``shell`` block whose first command starts with ``maglevsim``
  or ``python`` is run, command by command (a leading ``$ `` and ``#`` comments are dropped, a
  trailing backslash continues the line), each in that folder, and must exit 0: ``maglevsim ARGS``
  through :func:`maglevsim.cli.main` in this process (the function the installed ``maglevsim``
  command calls; the command itself is run by tests/monitoring/test_plugins.py), ``python`` as a
  subprocess of this interpreter, so that the package under test is the one that runs; other shell
  blocks (``pip install``, ``mkdocs serve``) are shown only;
- a block right after a line ``<!-- no-run -->`` is neither written nor run.
"""

from __future__ import annotations

import copy
import functools
import importlib.util
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

import maglevsim

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
NO_RUN = "<!-- no-run -->"
SHELL = {"console", "bash", "sh", "shell"}
RUNNERS = ("maglevsim", "python", "python3")
README_COMMANDS = (
    'python3 -m venv .venv && . .venv/bin/activate && pip install . && maglevsim paper --out out',
    'python3 -m venv .venv && . .venv/bin/activate && pip install ".[test]" && python -m pytest',
)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    # the copy of the package this process imports (installed, or src/ when editable): the site build
    # and the pages' commands share its compiled kernels' disk cache
    env["PYTHONPATH"] = os.pathsep.join([str(Path(maglevsim.__file__).resolve().parents[1]),
                                         *filter(None, [env.get("PYTHONPATH")])])
    env["MPLBACKEND"] = "Agg"
    env["NO_MKDOCS_2_WARNING"] = "1"        # mkdocs-material's notice about its successor, printed on every build
    return env


# --- the blocks of a page ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Block:
    """One fenced code block of a page: its language, its ``title`` (a file name) if any, its text."""

    page: str
    line: int
    lang: str
    title: str | None
    text: str
    no_run: bool

    @property
    def where(self) -> str:
        return f"{self.page}:{self.line}"

    @property
    def commands(self) -> list[str]:
        """The shell block's commands: ``$ `` dropped, continuations joined, blank and comment lines left out."""
        out, pending = [], ""
        for raw in self.text.splitlines():
            line = raw.strip()
            if line.startswith("$ "):
                line = line[2:]
            if not pending and (not line or line.startswith("#")):
                continue
            if line.endswith("\\"):
                pending += line[:-1] + " "
                continue
            out.append(pending + line)
            pending = ""
        if pending:
            out.append(pending)
        return out

    @property
    def runs(self) -> bool:
        if self.no_run or self.title:
            return False
        if self.lang == "python":
            return True
        return self.lang in SHELL and bool(self.commands) and self.commands[0].split()[0] in RUNNERS


FENCE = re.compile(r"^(?P<indent>[ \t]*)(?P<fence>`{3,}|~{3,})(?P<info>.*)$")


def blocks(path: Path) -> list[Block]:
    """Every fenced code block of the Markdown file ``path``, in order."""
    lines = path.read_text(encoding="utf-8").splitlines()
    found, k = [], 0
    page = str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else path.name
    while k < len(lines):
        m = FENCE.match(lines[k])
        if not m:
            k += 1
            continue
        indent, fence, info = m.group("indent"), m.group("fence"), m.group("info").strip()
        end = k + 1
        while end < len(lines) and not (lines[end].strip().startswith(fence)
                                         and set(lines[end].strip()) == {fence[0]}):
            end += 1
        assert end < len(lines), f"{page}:{k + 1}: code block not closed"
        body = [line[len(indent):] if line.startswith(indent) else line.lstrip() for line in lines[k + 1:end]]
        lang = re.match(r"[\w+-]*", info.lstrip("{. ")).group(0)
        title = re.search(r'title="([^"]+)"', info)
        previous = next((lines[j].strip() for j in range(k - 1, -1, -1) if lines[j].strip()), "")
        found.append(Block(page, k + 1, lang, title.group(1) if title else None, "\n".join(body) + "\n",
                           previous == NO_RUN))
        k = end + 1
    return found


def _argv(command: str, where: str) -> list[str]:
    words = shlex.split(command, comments=True)
    bad = [w for w in words if w in {"&&", "||", "|", ";", ">", ">>", "<", "&"}]
    assert not bad, f"{where}: {command!r}: {bad[0]!r} needs a shell; split the command or mark the block {NO_RUN}"
    assert words[0] in RUNNERS, (f"{where}: {command!r}: only commands starting with maglevsim or python run; "
                                 f"mark the block {NO_RUN} if it is not meant to run")
    if words[0] == "maglevsim":
        return [sys.executable, "-m", "maglevsim", *words[1:]]
    return [sys.executable, *words[1:]]


def _in_process(args: list[str]) -> tuple[int, str]:
    """``maglevsim ARGS`` in this process, in the current folder: its exit code and its stderr."""
    import contextlib
    import io

    from maglevsim.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(args)
        except SystemExit as exc:                     # argparse's own exits (--help, a bad option)
            code = exc.code if isinstance(exc.code, int) else 1
    return code, err.getvalue()


def run_page(path: Path, folder: Path) -> int:
    """Run the page's blocks in ``folder`` (see the module's docstring); the number of blocks run."""
    shutil.copytree(ROOT / "examples", folder / "examples")
    namespace: dict = {"__name__": "__main__"}
    ran = 0
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        for block in blocks(path):
            if block.title and not block.no_run:
                target = folder / block.title
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_text(block.text, encoding="utf-8")
            elif block.runs and block.lang == "python":
                code = compile(block.text, f"{block.where} (python block)", "exec")
                exec(code, namespace)                                   # noqa: S102 - the tutorial's own code
                ran += 1
            elif block.runs:
                for command in block.commands:
                    argv = _argv(command, block.where)
                    if argv[1:3] == ["-m", "maglevsim"]:
                        code, err = _in_process(argv[3:])
                    else:
                        done = subprocess.run(argv, cwd=folder, env=_env(), capture_output=True, text=True,
                                              timeout=300)
                        code, err = done.returncode, done.stderr
                    assert code == 0, f"{block.where}: {command!r} exited {code}:\n{err[-3000:]}"
                ran += 1
    finally:
        os.chdir(cwd)
        import matplotlib.pyplot as plt
        plt.close("all")
    return ran


TUTORIALS = [DOCS / "getting-started.md", *sorted(p for p in (DOCS / "tutorials").glob("*.md") if p.name != "index.md")]
GUIDES = sorted(p for p in (DOCS / "guide").glob("*.md") if p.name != "index.md")
RUN_PAGES = [ROOT / "README.md", *TUTORIALS, *GUIDES]


@functools.cache
def _figures_hook():
    """docs/_ext/figures.py, the build's hook that makes the tutorials' figures."""
    spec = importlib.util.spec_from_file_location("maglevsim_docs_figures", DOCS / "_ext" / "figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("page", RUN_PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_page_runs_as_written(page, tmp_path, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    ran = run_page(page, tmp_path)
    if page in TUTORIALS or page.name == "README.md":
        assert ran >= 1, f"{page.relative_to(ROOT)}: a tutorial with no code that runs"
    if page.parent == DOCS / "tutorials" and page.name in _figures_hook().WRITTEN_BY_PAGE:
        # the figures the page shows are files its commands wrote here: into the build's cache, where the
        # session's build of the site (the `site` fixture) finds them instead of running the commands again
        _figures_hook().store(page, tmp_path)


def test_tutorial_pages_exist():
    names = {p.stem for p in TUTORIALS}
    assert {"getting-started", "paper-run", "scenario-at-speed", "new-design", "validation", "campaign",
            "your-estimator"} <= names


def test_no_run_marks_are_few():
    """Most of what the pages show runs: the blocks held back are listed here, by page, and stay few."""
    held = {}
    for page in RUN_PAGES:
        n = sum(b.no_run for b in blocks(page))
        if n:
            held[str(page.relative_to(ROOT))] = n
    assert sum(held.values()) <= 8, held


def test_block_reader(tmp_path):
    """The reader of the pages' blocks, on a page written here: titles, languages, no-run marks, commands."""
    page = tmp_path / "page.md"
    page.write_text('Text\n\n```toml title="a.toml"\nx = 1\n```\n\n<!-- no-run -->\n```python\nboom()\n```\n'
                    '\n- item\n\n    ```console\n    $ maglevsim run a.toml \\\n        --out b  # a comment\n'
                    '    # a comment line\n    $ python x.py\n    ```\n\n```sh\npip install .\n```\n',
                    encoding="utf-8")
    found = blocks(page)
    assert [(b.lang, b.title, b.no_run, b.runs) for b in found] == [
        ("toml", "a.toml", False, False), ("python", None, True, False), ("console", None, False, True),
        ("sh", None, False, False)]
    assert found[2].commands == ["maglevsim run a.toml  --out b  # a comment", "python x.py"]
    assert _argv(found[2].commands[0], "x")[1:] == ["-m", "maglevsim", "run", "a.toml", "--out", "b"]
    with pytest.raises(AssertionError, match="needs a shell"):
        _argv("maglevsim run a.toml > out.txt", "x")


# --- the README and the getting-started page --------------------------------------------------------------------

def test_readme_commands():
    """The README's two commands, verbatim, in the README, on the getting-started page and in CI."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    started = (DOCS / "getting-started.md").read_text(encoding="utf-8")
    for command in README_COMMANDS:
        assert f"\n{command}\n" in readme
        assert f"\n{command}\n" in started
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").strip().splitlines()[-1]
    assert ci == README_COMMANDS[1]
    assert 'pip install ".[docs]" && mkdocs serve' in readme


# --- the site ---------------------------------------------------------------------------------------------------

def _build(config: Path, site: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config), "-d", str(site)],
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=600)


def _config() -> dict:
    return yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))


def _nav_pages(nav) -> list[str]:
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, list):
        return [p for item in nav for p in _nav_pages(item)]
    if isinstance(nav, dict):
        return [p for v in nav.values() for p in _nav_pages(v)]
    return []


@pytest.fixture(scope="session")
def site(tmp_path_factory):
    """The repository's site, built once per test session and shared by every test that reads it.

    Under pytest-xdist each worker has its own base temporary folder inside the session's; the
    site is built there, in the session's folder, by the first worker to take the lock, and the
    others wait for it and read the same site (or the same failure)."""
    from filelock import FileLock

    shared = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        shared = shared.parent                     # the session's folder, above every worker's
    out, failed = shared / "docs-site", shared / "docs-site.failed"
    with FileLock(str(shared / "docs-site.lock")):
        if not (out / "index.html").is_file() and not failed.is_file():
            done = _build(ROOT / "mkdocs.yml", out)
            if done.returncode != 0:
                failed.write_text(done.stderr[-5000:], encoding="utf-8")
    assert not failed.is_file(), f"mkdocs build --strict failed:\n{failed.read_text(encoding='utf-8')}"
    return out


def test_site_has_every_page(site):
    """Every page of the nav is built, and every Markdown file under docs/ is in the nav."""
    nav = _nav_pages(_config()["nav"])
    for page in nav:
        html = site / (page[:-3].removesuffix("index") + "/index.html" if page != "index.md" else "index.html")
        assert html.is_file(), page
    on_disk = {str(p.relative_to(DOCS)) for p in DOCS.rglob("*.md")}
    assert on_disk == set(nav), f"pages not in the nav: {on_disk - set(nav)}; in the nav, missing: {set(nav) - on_disk}"


def test_api_reference_is_generated(site):
    """One page per subpackage, with the objects of its ``__all__`` rendered from their docstrings."""
    import importlib
    import inspect
    for name in ["simulation", "scenario", "guideway", "fidelity", "analysis", "records", "validation",
                 "identification", "monitoring", "campaign", "blocks"]:
        html = (site / "api" / name / "index.html").read_text(encoding="utf-8")
        module = importlib.import_module(f"maglevsim.{name}")
        for member in module.__all__:
            obj = getattr(module, member)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                # a function named like its module (analysis.modes.modes) is rendered by its full path
                ids = {f'id="maglevsim.{name}.{member}"', f'id="maglevsim.{name}.{member}.{member}"'}
                assert any(i in html for i in ids), f"maglevsim.{name}.{member} not on api/{name}"
    simulation = (site / "api" / "simulation" / "index.html").read_text(encoding="utf-8")
    assert "Van Loan" in simulation                              # the package's docstring
    assert "x_final" in simulation                               # a dataclass's documented field


def test_benchmarks_page_is_benchmarks_md(site):
    """The benchmarks page is BENCHMARKS.md itself: each of its headings, and the cells of its simulation
    table's first row, are on the page."""
    import html as htmllib
    page = htmllib.unescape(re.sub(r"<[^>]+>", "", (site / "benchmarks" / "index.html").read_text(encoding="utf-8")))
    source = (ROOT / "BENCHMARKS.md").read_text(encoding="utf-8")
    headings = [line.lstrip("# ").replace("`", "") for line in source.splitlines() if line.startswith("## ")]
    assert len(headings) >= 5
    for heading in headings:
        assert heading in page, heading
    rows = [line for line in source.splitlines() if line.startswith("| (a) one record")]
    cells = [cell.strip().replace("`", "") for row in rows for cell in row.strip("|").split("|") if cell.strip()]
    assert cells and all(cell in page for cell in cells), [cell for cell in cells if cell not in page]


def test_site_fetches_nothing(site):
    """No page loads a font, a script or a stylesheet from another host (the build fetches nothing either)."""
    assert _config()["theme"]["font"] is False
    for html in site.rglob("*.html"):
        text = html.read_text(encoding="utf-8")
        remote = re.findall(r'<(?:link|script)[^>]+(?:href|src)="(https?:)?//[^"]+"', text)
        assert not remote, (html, remote)


#: the figures each tutorial shows, made by the build (docs/_ext/figures.py)
TUTORIAL_FIGURES = {
    "paper-run": ["paper-run-clearances.png", "paper-run-currents.png"],
    "scenario-at-speed": ["scenario-at-speed-time.png"],
    "new-design": ["new-design-contact-risk.png"],
    "your-estimator": ["your-estimator-estimate-vs-truth.png"],
}


def test_tutorials_show_their_figures(site):
    """The tutorials' figures are on their pages and in the site: PNG images, each under 150 kB,
    and every image a tutorial page shows is there."""
    for page, names in TUTORIAL_FIGURES.items():
        html = (site / "tutorials" / page / "index.html").read_text(encoding="utf-8")
        shown = re.findall(r'<img[^>]+src="([^"]+)"', html)
        for name in names:
            assert f"../figures/{name}" in shown, (page, name, shown)
        for src in shown:
            png = (site / "tutorials" / page / src).resolve()
            assert png.is_file(), (page, src)
            data = png.read_bytes()
            assert data[:8] == b"\x89PNG\r\n\x1a\n", (page, src)
            assert len(data) < 150_000, (page, src, len(data))
            width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
            assert width >= 600 and height >= 300, (page, src, width, height)


def test_formulas_are_mathml(site):
    """The formulas are MathML in the pages themselves: none is left as LaTeX for a script, and no
    page loads a math script (MathJax, KaTeX), from anywhere."""
    model = (site / "model" / "index.html").read_text(encoding="utf-8")
    assert model.count("<math") >= 10
    assert '<math xmlns="http://www.w3.org/1998/Math/MathML" display="block">' in model
    assert "<mfrac>" in model and "<msup>" in model
    paper = (site / "tutorials" / "paper-run" / "index.html").read_text(encoding="utf-8")
    assert "<math" in paper
    for html in site.rglob("*.html"):
        text = html.read_text(encoding="utf-8")
        assert not re.search(r'class="arithmatex">\\[(\[]', text), html           # converted, every one
        assert not re.search(r"(?i)<script[^>]+(mathjax|katex)", text), html
        assert not re.search(r"(?i)<link[^>]+katex", text), html


def test_mathml_of_a_formula():
    """The conversion on formulas whose MathML is known: a fraction, a power, a display."""
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        from mathml import to_mathml
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    inline = to_mathml(r"\frac{a}{b^2}", display=False)
    assert re.sub(r"\s+", "", inline) == ('<mathxmlns="http://www.w3.org/1998/Math/MathML"display="inline"><mrow>'
                                          "<mfrac><mrow><mi>a</mi></mrow><mrow><msup><mi>b</mi><mn>2</mn></msup>"
                                          "</mrow></mfrac></mrow></math>")
    assert 'display="block"' in to_mathml("x &lt; 1", display=True)
    assert "<mo>&#x0003C;</mo>" in to_mathml("x &lt; 1", display=True)        # the page's HTML escape read: "<"


def test_api_signatures_are_formatted(site):
    """A long signature is set on lines of its own, one parameter a line, as the formatter does."""
    api = (site / "api" / "simulation" / "index.html").read_text(encoding="utf-8")
    m = re.search(r'id="maglevsim\.simulation\.simulate".*?<div class="doc-signature highlight"><pre>(.*?)</pre>',
                  api, flags=re.DOTALL)
    assert m, "no separate signature for maglevsim.simulation.simulate"
    import html as htmllib
    signature = htmllib.unescape(re.sub(r"<[^>]+>", "", m.group(1)))
    lines = signature.strip().splitlines()
    assert len(lines) >= 4, signature
    assert lines[0].startswith("simulate(") and lines[-1].startswith(")"), signature


def _small_site(tmp_path: Path, page: str, nav: list) -> subprocess.CompletedProcess:
    """A site of the repository's configuration with one page of its own (and the nav given)."""
    config = copy.deepcopy(_config())
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text(page, encoding="utf-8")
    config["docs_dir"] = str(docs)
    config["nav"] = nav
    config.pop("watch", None)
    config["hooks"] = [str(ROOT / h) for h in config.get("hooks", [])]
    for plugin in config["plugins"]:
        if isinstance(plugin, dict) and "mkdocstrings" in plugin:
            python = plugin["mkdocstrings"]["handlers"]["python"]
            python["paths"] = [str(ROOT / p) for p in python["paths"]]
            python["options"]["extensions"] = [str(ROOT / e) for e in python["options"]["extensions"]]
    for ext in config["markdown_extensions"]:
        if isinstance(ext, dict) and "pymdownx.snippets" in ext:
            ext["pymdownx.snippets"]["base_path"] = [str(ROOT)]
    path = tmp_path / "mkdocs.yml"
    path.write_text(yaml.safe_dump(config), encoding="utf-8")
    return _build(path, tmp_path / "site")


def test_site_resolves_references(site):
    """The tutorials' cross-references to the API reference are links to the objects' anchors."""
    page = (site / "tutorials" / "paper-run" / "index.html").read_text(encoding="utf-8")
    assert 'href="../../api/simulation/#maglevsim.simulation.simulate"' in page
    assert 'href="../../api/maglevsim/#maglevsim.closed_loop"' in page
    api = (site / "api" / "simulation" / "index.html").read_text(encoding="utf-8")
    assert 'href="#maglevsim.simulation.simulate_stream"' in api         # a Sphinx role of a docstring, linked
    assert ":func:" not in api and ":class:" not in api


def test_strict_build_fails_on_a_broken_reference_and_a_missing_page(tmp_path):
    """A site of the same configuration whose page names an object that does not exist, and whose
    nav lists a page that does not exist, is refused, naming both."""
    page = ("# A page\n\nSee [simulate][maglevsim.simulation.simulate] and "
            "[this][maglevsim.simulation.no_such_function].\n\n::: maglevsim.simulation.simulate\n")
    done = _small_site(tmp_path, page, ["index.md", {"Gone": "gone.md"}])
    assert done.returncode != 0
    assert "maglevsim.simulation.no_such_function" in done.stderr
    assert "gone.md" in done.stderr
