"""A mkdocs hook: the tutorials' figures, made when the site is built.

Each figure is what the tutorial's own command writes, run on the tutorial's own files (the
blocks with a ``title="NAME"`` of its page), so the page shows the figure a reader gets:

- ``paper-run.md``: ``maglevsim paper``'s ``clearances.png`` and ``currents.png``, the paper's
  Figs. 6 and 7 reproduced;
- ``scenario-at-speed.md``: ``maglevsim run speed.toml``'s ``time.png``, the scenario's signals;
- ``your-estimator.md``: the joints that ``maglevsim estimate`` finds on ``bench.toml``'s record,
  with the built-in method and with the page's ``my_estimator.py``, against the scenario's truth
  (``joints.csv`` of ``maglevsim run``), drawn here;
- ``new-design.md``: ``maglevsim analyze``'s ``contact_risk.png`` for ``mine.toml``, the contact
  envelope.

The figures are written to ``tutorials/figures/`` of the site. Making them takes some seconds, so
each page's figures are kept in a cache (``.cache/docs-figures/`` of the repository) under a hash
of everything they come from: this file, the page, every file of ``src/maglevsim`` and the
versions of numpy, scipy and matplotlib. A cached figure is therefore the one a fresh build makes.
The tests that run the pages as written put the figures their runs wrote into the cache too
(:func:`store`, for the pages whose figures are their commands' own files), so that a test
session's build of the site finds them there.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import re
import shutil
import tempfile
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[2]
CACHE = ROOT / ".cache" / "docs-figures"
SITE_FOLDER = "tutorials/figures"
FENCE = re.compile(r'^```\w*[^\n]*title="(?P<name>[^"]+)"[^\n]*\n(?P<body>.*?)^```\s*$', flags=re.DOTALL | re.MULTILINE)


def page_files(page: Path) -> dict[str, str]:
    """The files a tutorial page writes: its blocks with ``title="NAME"``, by name."""
    return {m.group("name"): m.group("body") for m in FENCE.finditer(page.read_text(encoding="utf-8"))}


def _maglevsim(*args: str) -> None:
    """Run ``maglevsim ARGS`` in this process (the current folder), quietly; fail on a non-zero exit
    other than ``analyze``'s 1 for an unstable design."""
    from maglevsim.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        code = main(list(args))
    if code not in (0, None):
        raise RuntimeError(f"maglevsim {' '.join(args)} exited {code}:\n{out.getvalue()[-2000:]}")


def paper_run(folder: Path) -> dict[str, Path]:
    _maglevsim("paper", "--out", "out")
    return {"paper-run-clearances.png": folder / "out" / "clearances.png",
            "paper-run-currents.png": folder / "out" / "currents.png"}


def scenario_at_speed_written(folder: Path) -> dict[str, Path]:
    return {"scenario-at-speed-time.png": folder / "run" / "time.png"}


def scenario_at_speed(folder: Path) -> dict[str, Path]:
    _maglevsim("run", "speed.toml", "--out", "run")
    return scenario_at_speed_written(folder)


def new_design_written(folder: Path) -> dict[str, Path]:
    return {"new-design-contact-risk.png": folder / "analysis" / "contact_risk.png"}


def new_design(folder: Path) -> dict[str, Path]:
    _maglevsim("analyze", "--params", "mine.toml", "--out", "analysis", "--speeds", "5 m/s,20 m/s",
               "--margin", "1 mm")
    return new_design_written(folder)


def your_estimator(folder: Path) -> dict[str, Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    _maglevsim("run", "bench.toml", "--out", "run", "--no-plots")
    methods = {"model": "built-in model", "my_estimator.py:estimate": "my_estimator.py"}
    found = {}
    for k, method in enumerate(methods):
        _maglevsim("estimate", "run/measured.csv", "--speed", "20 m/s", "--out", f"est{k}", "--method", method)
        found[method] = pd.read_csv(folder / f"est{k}" / "joints.csv", comment="#")
    truth = pd.read_csv(folder / "run" / "joints.csv")
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True, sharey=True)
    for ax, rail in zip(axes, ("left", "right")):
        on = truth[truth["rail"].isin([rail, "both"])]
        ax.vlines(on["x"], 0, 1e3 * on["height"], color="0.6", lw=6, alpha=0.6, label="true joints")
        for (method, label), marker in zip(methods.items(), ("o", "x")):
            est = found[method][found[method]["rail"] == rail]
            ax.plot(est["x"], 1e3 * est["height"], marker, ms=8, mew=1.5, mfc="none", ls="none",
                    label=f"estimated: {label}")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylabel("height [mm]")
        ax.set_title(f"{rail} rail")
        ax.grid(True, alpha=0.3)
    top = 1e3 * max(truth["height"].abs().max(), *(f["height"].abs().max() for f in found.values()))
    axes[0].set_ylim(min(0.0, axes[0].get_ylim()[0]), 1.5 * top)
    axes[0].legend(loc="upper center", ncol=3, fontsize=8)
    axes[-1].set_xlabel("x [m]")
    fig.suptitle("Joints found on bench.toml's record against the scenario's truth")
    fig.tight_layout()
    path = folder / "estimate-vs-truth.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return {"your-estimator-estimate-vs-truth.png": path}


#: page under docs/tutorials/ -> the function that makes its figures in a folder holding the page's files
FIGURES = {"paper-run.md": paper_run, "scenario-at-speed.md": scenario_at_speed, "new-design.md": new_design,
           "your-estimator.md": your_estimator}
#: page under docs/tutorials/ whose figures are files its own commands write, as the page writes them -> where
#: they are in a folder in which the page's commands ran (see :func:`store`)
WRITTEN_BY_PAGE = {"scenario-at-speed.md": scenario_at_speed_written, "new-design.md": new_design_written}


def _small_png(source: Path, target: Path) -> None:
    """``source`` written to ``target`` with a palette of 256 colours: the same picture (a figure
    of a few line colours on white), a third of the bytes."""
    from PIL import Image

    with Image.open(source) as image:
        image.convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT).save(target, optimize=True)


def source_hash(page: Path) -> str:
    """The hash of everything a page's figures come from (see the module's docstring)."""
    import matplotlib
    import numpy
    import scipy

    h = hashlib.sha256()
    for path in [Path(__file__), page, *sorted((ROOT / "src" / "maglevsim").rglob("*"))]:
        if path.is_file() and "__pycache__" not in path.parts:
            h.update(str(path.relative_to(ROOT)).encode() + b"\0" + path.read_bytes() + b"\0")
    h.update(f"{numpy.__version__} {scipy.__version__} {matplotlib.__version__}".encode())
    return h.hexdigest()[:20]


def _cached(page: Path, cache: Path, figures) -> Path:
    """The cache's folder of ``page``'s figures, filled from ``figures(tmp)`` (name -> PNG, made in a
    temporary folder ``tmp`` of the cache) unless it is there."""
    folder = cache / f"{page.stem}-{source_hash(page)}"
    if not folder.is_dir():
        cache.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=cache) as tmp:
            made = Path(tmp) / "figures"
            made.mkdir()
            for name, path in figures(Path(tmp)).items():
                _small_png(path, made / name)
            for old in cache.glob(f"{page.stem}-*"):
                shutil.rmtree(old, ignore_errors=True)
            try:
                os.replace(made, folder)
            except OSError:                           # made at the same time by another build
                if not folder.is_dir():
                    raise
    return folder


def make(page: Path, cache: Path = CACHE) -> dict[str, Path]:
    """The figures of ``page`` (one of :data:`FIGURES`), made or read from the cache: name -> PNG."""
    def figures(tmp: Path) -> dict[str, Path]:
        work = tmp / "work"
        work.mkdir()
        for name, text in page_files(page).items():
            (work / name).write_text(text, encoding="utf-8")
        cwd = os.getcwd()
        os.chdir(work)
        try:
            return FIGURES[page.name](work)
        finally:
            os.chdir(cwd)

    folder = _cached(page, cache, figures)
    return {p.name: p for p in sorted(folder.glob("*.png"))}


def store(page: Path, ran: Path, cache: Path = CACHE) -> dict[str, Path]:
    """The figures of ``page`` (one of :data:`WRITTEN_BY_PAGE`) taken from ``ran``, a folder in which
    the page's commands ran (as the tests of the pages run them), into the cache unless there: the
    build then uses them instead of running the same commands again. Name -> PNG in the cache."""
    written = WRITTEN_BY_PAGE[page.name](ran)
    missing = [str(path) for path in written.values() if not path.is_file()]
    if missing:
        raise FileNotFoundError(f"{page.name}: its commands did not write {', '.join(missing)}")
    folder = _cached(page, cache, lambda tmp: written)
    return {p.name: p for p in sorted(folder.glob("*.png"))}


def on_files(files, config, **kwargs):  # noqa: D103 - mkdocs' hook
    tutorials = Path(config["docs_dir"]) / "tutorials"
    for name in FIGURES:
        page = tutorials / name
        if not page.is_file():
            continue
        for figure, path in make(page).items():
            files.append(File.generated(config, f"{SITE_FOLDER}/{figure}", abs_src_path=str(path)))
    return files
