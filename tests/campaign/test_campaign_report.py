"""Estimators side by side over a campaign: the per-scenario conditions (truth model, the vehicle
told, the mismatch, inverse crime or realistic), the waveband columns, and the HTML report (it
parses, its numbers are the CSV's, a plug-in beside a built-in method)."""

import base64
import math
from html.parser import HTMLParser
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from maglevsim import Parameters
from maglevsim.campaign import read_table, score_campaign
from maglevsim.campaign.report import CASE_LABELS, COLUMNS
from maglevsim.campaign.store import scenario_name
from maglevsim.cli import main
from maglevsim.monitoring import Record, estimate_double_integration
from maglevsim.monitoring.score import score_bands

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "plugin_estimator.py"

BASE = """
[run]
duration = "4 s"
sample_rate = "2 kHz"
speed = "15 m/s"

[[guideway.joint]]
rail = "left"
position = "20 m"
height = "1 mm"

[[guideway.joint]]
rail = "right"
position = "35 m"
height = "-0.6 mm"

[guideway.random]
spectrum = "german-low"
band = ["1 m", "40 m"]
seed = 1

[noise]
gap = "1 um"
current = "5 mA"
acceleration = "0.01 m/s^2"
seed = 1
"""
CAMPAIGN = """
[campaign]
base = "base.toml"
scenarios = 6
seed = 11

[vary]
"run.speed" = { uniform = ["15 m/s", "20 m/s"] }
"vehicle.K_z" = { choice = ["-215 N/mm", "-200 N/mm"] }
"noise.gap" = { choice = ["1 um", "3 um"] }
"""


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    (root / "base.toml").write_text(BASE)
    (root / "c.toml").write_text(CAMPAIGN)
    assert main(["campaign", str(root / "c.toml"), "--out", str(root / "d.h5"), "--workers", "1"]) == 0
    return root / "d.h5"


class Page(HTMLParser):
    """The tables (header cells, rows of cell texts), the headings and the images of a page."""

    def __init__(self):
        super().__init__()
        self.tables, self.headings, self.images = [], [], []
        self._cell = self._row = self._heading = None
        self._in_head = False

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append({"head": [], "rows": []})
        elif tag == "thead":
            self._in_head = True
        elif tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = ""
        elif tag in ("h1", "h2"):
            self._heading = ""
        elif tag == "img":
            self.images.append(dict(attrs)["src"])

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self._row.append(self._cell)
            self._cell = None
        elif tag == "thead":
            self._in_head = False
        elif tag == "tr":
            if self._in_head:
                self.tables[-1]["head"] = self._row
            else:
                self.tables[-1]["rows"].append(self._row)
            self._row = None
        elif tag in ("h1", "h2"):
            self.headings.append(self._heading)
            self._heading = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data
        if self._heading is not None:
            self._heading += data


def parse(path):
    page = Page()
    page.feed(Path(path).read_text(encoding="utf-8"))
    page.close()
    return page


def same(cell: str, value: float) -> bool:
    """A report cell (4 significant digits) against the CSV's value in the report's unit."""
    if cell == "n/a":
        return not math.isfinite(value)
    return math.isclose(float(cell), value, rel_tol=5e-4, abs_tol=1e-12)


@pytest.fixture(scope="module")
def side_by_side(dataset):
    out = dataset.with_name("both.csv")
    assert main(["score-campaign", str(dataset), "--method", "double-integration", "--method",
                 f"{EXAMPLE}:estimate", "--workers", "2", "--out", str(out)]) == 0
    return out


def test_the_conditions_of_every_row(side_by_side, dataset):
    per = pd.read_csv(side_by_side, keep_default_na=False, na_values=[""])
    assert set(per["method"]) == {"double-integration", f"{EXAMPLE}:estimate"} and len(per) == 12
    assert (per["truth_model"] == "linear").all() and (per["told"] == "base").all()
    for _, row in per.iterrows():
        if row["vehicle.K_z [N/mm]"] == -200:
            # the estimator is told the base's -215 N/mm: 215 / 200 - 1
            assert row["mismatch"] == pytest.approx(0.075, rel=1e-12)
            assert row["mismatch_keys"] == "K_z +7.5 %" and row["case"] == "realistic"
        else:
            assert row["mismatch"] == 0 and pd.isna(row["mismatch_keys"]) and row["case"] == "inverse crime"
    assert {"short_rmse_m", "d1_rmse_m", "d2_rmse_m"} <= set(per.columns)


def test_the_waveband_columns_are_both_rails_pooled(side_by_side, dataset):
    per = pd.read_csv(side_by_side)
    row = per[per["method"] == "double-integration"].iloc[0]
    with h5py.File(dataset) as f:
        g = f["scenarios"][scenario_name(int(row["index"]), 6)]
        meas, truth = read_table(g["measured"]), read_table(g["truth"])
    record = Record(meas["t"], {k[:-5]: v for k, v in meas.items() if k.endswith("_meas")},
                    np.interp(meas["t"], truth["t"], truth["speed"]), float(np.interp(meas["t"][0], truth["t"],
                                                                                       truth["x_front"])))
    est = estimate_double_integration(record, Parameters.paper())
    bands = score_bands(est.x, est.profile, truth["x_front"], np.column_stack([truth["h1"], truth["h3"]]))
    for col, name in (("short_rmse_m", "short"), ("d1_rmse_m", "D1"), ("d2_rmse_m", "D2")):
        e = np.array([b.rmse for b in bands if b.band == name])
        expected = float(np.sqrt(np.mean(e**2)))
        assert (math.isnan(expected) and math.isnan(row[col])) or row[col] == pytest.approx(expected, rel=1e-9)
    assert math.isfinite(row["d1_rmse_m"]) and math.isfinite(row["short_rmse_m"])
    # pooled over the scenarios of a bin: the RMS of theirs
    bins = pd.read_csv(side_by_side.with_name("both_by_quantity.csv"))
    for method, rows in per.groupby("method"):
        everything = bins[(bins["method"] == method) & (bins["quantity"] == "all")].iloc[0]
        assert everything["d1_rmse_m"] == pytest.approx(np.sqrt(np.mean(rows["d1_rmse_m"] ** 2)), rel=1e-12)


def test_the_report_parses_and_its_numbers_are_the_csvs(side_by_side):
    report = side_by_side.with_name("both.html")
    page = parse(report)
    bins = pd.read_csv(side_by_side.with_name("both_by_quantity.csv"), keep_default_na=False, na_values=[""])
    assert "Methods against conditions" in page.headings and "Inverse crime against realistic" in page.headings
    table = next(t for t in page.tables if t["head"][:3] == ["quantity", "bin", "method"])
    assert table["head"][3:] == [h for h, _ in COLUMNS.values()]
    assert len(table["rows"]) == len(bins)
    labels = {v: k for k, v in CASE_LABELS.items()}
    seen = {}
    for cells in table["rows"]:
        q, b, method = cells[:3]
        b = labels.get(b, b) if q == "case" else b
        sel = bins[(bins["quantity"] == q) & (bins["bin"].astype(str) == b) & (bins["method"] == method)]
        assert len(sel) == 1, (q, b, method)
        for cell, (col, (_, scale)) in zip(cells[3:], COLUMNS.items()):
            assert same(cell, float(sel.iloc[0][col]) * scale), (q, b, method, col, cell)
        seen.setdefault((q, b), set()).add(method)
    # the plug-in and the built-in method side by side in every bin
    assert all(m == {"double-integration", f"{EXAMPLE}:estimate"} for m in seen.values())
    cases = next(t for t in page.tables if t["head"][:2] == ["case", "method"])
    assert {(r[0], r[1]) for r in cases["rows"]} == {(CASE_LABELS[c], m) for c in ("inverse crime", "realistic")
                                                      for m in ("double-integration", f"{EXAMPLE}:estimate")}
    # one embedded figure per drawn quantity (and the mismatch, which varies here), each a PNG
    quantities = [q for q in dict.fromkeys(bins["quantity"]) if q not in ("all", "case")]
    assert len(page.images) == len(quantities) == 4
    for src in page.images:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def one_method(dataset):
    """``score-campaign`` of one method without ``--out``: what it prints, and the dataset."""
    import contextlib
    import io

    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["score-campaign", str(dataset), "--method", "double-integration", "--workers", "1"]) == 0
    return printed.getvalue(), dataset


def test_one_method_keeps_its_files(one_method):
    printed, dataset = one_method
    for name in ("d.double-integration.csv", "d.double-integration_by_quantity.csv", "d.double-integration.html"):
        assert (dataset.with_name(name)).is_file(), name
    assert "double-integration: 6 scenarios scored" in printed


def test_told_each_scenarios_vehicle_every_case_is_the_inverse_crime(dataset):
    scores = score_campaign(dataset, "double-integration", params="scenario", workers=1)
    per = scores.per_scenario
    assert (per["told"] == "scenario").all() and (per["mismatch"] == 0).all()
    assert (per["case"] == "inverse crime").all()
    assert list(scores.by_quantity.loc[scores.by_quantity["quantity"] == "case", "bin"]) == ["inverse crime"]


def test_a_given_vehicle_is_named_and_its_mismatch_measured(dataset, tmp_path):
    p = Parameters.paper().replace(m="165 kg")
    scores = score_campaign(dataset, "double-integration", params=p, workers=1, told="heavy.toml")
    per = scores.per_scenario
    assert (per["told"] == "heavy.toml").all() and (per["case"] == "realistic").all()
    # the told mass 10 % above every scenario's; K_z 7.5 % off where the scenario drew -200 N/mm
    light = per["vehicle.K_z [N/mm]"] == -215
    assert np.allclose(per.loc[light, "mismatch"], 0.1, rtol=1e-12)
    assert np.allclose(per.loc[~light, "mismatch"], 0.1, rtol=1e-12)
    assert all(k.startswith("m +10 %") for k in per.loc[light, "mismatch_keys"])


def test_the_waveband_columns_per_rail_and_the_run_time(side_by_side, dataset):
    """Each rail's error and content in each band are score_bands' own, recomputed here from the
    stored record; pooled, the relative error is the pooled error over the pooled content, and
    the run time per hour of record is the time summed over the record's duration summed."""
    per = pd.read_csv(side_by_side)
    row = per[per["method"] == "double-integration"].iloc[0]
    with h5py.File(dataset) as f:
        g = f["scenarios"][scenario_name(int(row["index"]), 6)]
        meas, truth = read_table(g["measured"]), read_table(g["truth"])
    record = Record(meas["t"], {k[:-5]: v for k, v in meas.items() if k.endswith("_meas")},
                    np.interp(meas["t"], truth["t"], truth["speed"]), float(np.interp(meas["t"][0], truth["t"],
                                                                                       truth["x_front"])))
    est = estimate_double_integration(record, Parameters.paper())
    for b in score_bands(est.x, est.profile, truth["x_front"], np.column_stack([truth["h1"], truth["h3"]])):
        stem = f"{b.band.lower()}_{b.rail}"
        for col, value in ((f"{stem}_rmse_m", b.rmse), (f"{stem}_content_m", b.truth_rms)):
            assert (math.isnan(value) and math.isnan(row[col])) or row[col] == pytest.approx(value, rel=1e-9), col
    assert row["record_s"] == pytest.approx(meas["t"][-1] - meas["t"][0], rel=1e-12) and row["estimate_s"] > 0
    bins = pd.read_csv(side_by_side.with_name("both_by_quantity.csv"))
    for method, rows in per.groupby("method"):
        everything = bins[(bins["method"] == method) & (bins["quantity"] == "all")].iloc[0]
        e, c = (np.sqrt(np.mean(rows[f"d1_left_{w}"] ** 2)) for w in ("rmse_m", "content_m"))
        assert everything["d1_left_relative"] == pytest.approx(e / c, rel=1e-12)
        assert everything["estimate_min_per_hour"] == pytest.approx(
            60 * rows["estimate_s"].sum() / rows["record_s"].sum(), rel=1e-9)


def test_no_empty_panels_and_the_methods_apart(side_by_side, dataset):
    """The records are 4 s at 15-20 m/s (60-80 m): a waveband is scored on records longer than
    twice its longest wavelength, so D2 (25-70 m) has no value and no panel, and the page says so
    in one line; the two methods have their own markers and line styles, and the errors they
    share in every scenario are named."""
    from maglevsim.campaign import score_campaign_methods
    from maglevsim.campaign.report import error_figure, plotted_columns
    from maglevsim.monitoring.plugins import resolve_method

    per = pd.read_csv(side_by_side)
    empty = {c for c in ("recall", "height_rmse_m", "position_rmse_m", "profile_rmse_m", "short_rmse_m", "d1_rmse_m",
                         "d2_rmse_m") if per[c].isna().all()}
    assert "d2_rmse_m" in empty
    html_text = side_by_side.with_name("both.html").read_text(encoding="utf-8")
    assert html_text.count("Not drawn: ") == 1 and "D2 25-70 m [um]" in html_text.split("Not drawn: ")[1][:60]
    scores = score_campaign_methods(dataset, [resolve_method("double-integration"),
                                              resolve_method(f"{EXAMPLE}:estimate")], workers=1)
    kept, omitted = plotted_columns(scores)
    assert set(omitted) == empty
    fig = error_figure(scores, "noise.gap [um]")
    titles = [ax.get_title() for ax in fig.axes if ax.axison]
    assert titles == [COLUMNS[c][0] for c in kept]
    first = next(ax for ax in fig.axes if ax.axison)
    markers = [ln.get_marker() for ln in first.lines if ln.get_linestyle() in ("None", "none", "")]
    assert len(markers) == 2 and markers[0] != markers[1]
    a, b = (scores[0].per_scenario["recall"].to_numpy(), scores[1].per_scenario["recall"].to_numpy())
    if np.array_equal(a, b):
        assert "in every scenario" in html_text and "recall [%]" in html_text.split("Equal in every scenario")[1]
    import matplotlib.pyplot as plt
    plt.close(fig)


def test_the_terminal_tables_fit_100_columns(one_method):
    """score-campaign's tables, split as needed, never print a line over 100 characters, and every
    column of the pooled CSV is still printed (its heading, possibly wrapped)."""
    printed, dataset = one_method
    assert max(len(line) for line in printed.splitlines()) <= 100
    words = set(printed.split())
    for col in ("recall", "precision", "height_rmse", "d1_rmse", "scenarios", "n_matched"):
        assert col in words, col
    bins = pd.read_csv(dataset.with_name("d.double-integration_by_quantity.csv"))
    # each split table repeats the rows' names: every bin appears once per table
    lines = printed.splitlines()
    tables = sum(line.startswith("quantity ") for line in lines)
    rows = sum(line.startswith("noise.gap [um] ") for line in lines)
    assert tables >= 2 and rows == tables * (bins["quantity"] == "noise.gap [um]").sum()
