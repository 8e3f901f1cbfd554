"""The command line: the paper run end to end, the template, and one-line errors."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from maglevsim import Parameters
from maglevsim.cli import main


PNG = b"\x89PNG\r\n\x1a\n"


def run_cli(capsys, *args):
    """``maglevsim ARGS`` in this process (the command line's behaviour, not its launch: that is
    test_python_dash_m_maglevsim_is_the_command_line's); its exit code, stdout and stderr."""
    capsys.readouterr()
    try:
        code = main(list(args))
    except SystemExit as exc:                     # argparse's errors and --version
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def test_paper_command(tmp_path, params):
    code = main(["paper", "--out", str(tmp_path / "o")])
    assert code == 0
    df = pd.read_csv(tmp_path / "o" / "paper.csv")
    assert list(df.columns[:5]) == ["t", "c1", "c2", "c3", "c4"] and df.columns[-1] == "theta"
    assert df["t"].iloc[-1] == pytest.approx(5.0)
    # statics of docs/model.md at the end of the record
    assert df["c2"].iloc[-1] == pytest.approx(-0.75e-3, rel=1e-5)
    assert df["i2"].iloc[-1] == pytest.approx(params.K_p * params.K_sense * 0.25e-3, rel=1e-5)
    for name in ("clearances.png", "currents.png"):
        assert (tmp_path / "o" / name).read_bytes()[:8] == PNG


def test_paper_height_and_speed_options(tmp_path, undrawn_figures):
    assert main(["paper", "--out", str(tmp_path), "--height", "0.5 mm", "--speed", "1 m/s"]) == 0
    df = pd.read_csv(tmp_path / "paper.csv")
    assert df["c2"].iloc[-1] == pytest.approx(-0.375e-3, rel=1e-5)
    # the transition starts at 2.5 s and lasts lambda / v = 20 ms
    t, h_seen = df["t"].to_numpy(), df["g2"].to_numpy() - df["c2"].to_numpy()
    assert np.all(np.abs(h_seen[t < 2.5]) < 1e-12)
    assert np.allclose(h_seen[t > 2.52], 0.5e-3)


def test_params_template_round_trips(tmp_path, undrawn_figures):
    f = tmp_path / "p.toml"
    assert main(["params", "--out", str(f)]) == 0
    back, paper = Parameters.from_toml(f), Parameters.paper()
    # the file carries 12 significant digits
    for key, value in vars(paper).items():
        assert getattr(back, key) == pytest.approx(value, rel=1e-12), key
    assert main(["paper", "--out", str(tmp_path / "o"), "--params", str(f)]) == 0


@pytest.mark.parametrize("args, fragment", [
    (["paper", "--out", "X", "--speed", "1"], "--speed"),
    (["paper", "--out", "X", "--height", "1 kg"], "--height"),
    (["paper", "--out", "X", "--params", "/no/such/file.toml"], "cannot read"),
    (["paper", "--out", "X", "--colour", "red"], "unrecognized arguments"),
    (["frobnicate"], "invalid choice"),
])
def test_errors_are_one_line(tmp_path, args, fragment, capsys):
    args = [a.replace("X", str(tmp_path / "o")) for a in args]
    code, out, err = run_cli(capsys, *args)
    assert code != 0
    assert fragment in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_bad_parameter_file_message(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text('K_z = "-215 kg"\n')
    code, _, err = run_cli(capsys, "paper", "--out", str(tmp_path / "o"), "--params", str(f))
    assert code == 2 and "K_z" in err and "wrong dimension" in err and len(err.strip().splitlines()) == 1


def test_unstable_parameters_message(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text('K_p = "0.5 V/V"\n')
    code, _, err = run_cli(capsys, "paper", "--out", str(tmp_path / "o"), "--params", str(f))
    assert code == 2 and "unstable" in err and len(err.strip().splitlines()) == 1


# -- the house: the command line on top, the library below it -------------------------------------
def _cli_imports(source: str, package: list[str]) -> list[int]:
    """Lines of ``source`` (a module of ``package``) importing maglevsim.cli, absolute or relative."""
    import ast

    lines = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        if any(t == "maglevsim.cli" or t.startswith("maglevsim.cli.") for t in targets):
            lines.append(node.lineno)
    return lines


def test_the_import_check_sees_every_form():
    src = ("import numpy\nfrom ..cli import CliError\nfrom .. import cli\nfrom ..clip import x\n"
           "def f():\n    import maglevsim.cli.common\nfrom . import cli\n")
    assert _cli_imports(src, ["maglevsim", "fidelity"]) == [2, 3, 6]
    assert _cli_imports("from . import cli\n", ["maglevsim"]) == [1]


def test_library_never_imports_the_command_line():
    """No module of maglevsim outside maglevsim.cli imports maglevsim.cli (at the top or in a function)."""
    from pathlib import Path

    import maglevsim

    root = Path(maglevsim.__file__).parent
    modules = [p for p in root.rglob("*.py") if p.relative_to(root).parts[0] != "cli"
               and p.relative_to(root) != Path("__main__.py")]  # `python -m maglevsim` runs the command line
    assert len(modules) > 40
    sources = {p: p.read_text(encoding="utf-8") for p in modules}
    # an import of maglevsim.cli names the module "cli" in its text: a module without it imports none
    offenders = [f"{p.relative_to(root)}:{line}" for p, source in sources.items() if "cli" in source
                 for line in _cli_imports(source, ["maglevsim", *p.relative_to(root).parent.parts])]
    assert offenders == []


def test_python_dash_m_maglevsim_is_the_command_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "maglevsim", "scenario", "--paper"], capture_output=True, text=True)
    assert proc.returncode == 0 and "[[jump]]" in proc.stdout
    proc = subprocess.run([sys.executable, "-m", "maglevsim", "frobnicate"], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.startswith("maglevsim: error: ")
