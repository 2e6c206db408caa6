"""Figures a paper can take: PDF/SVG (vector) or PNG at any dpi, titles optional, and notes
and legends that never sit on the data."""

from __future__ import annotations

import shutil
import struct
import subprocess

import matplotlib.pyplot as plt
import pytest
from typer.testing import CliRunner

from ubf_verify.cli import app
from ubf_verify.report.figures import FIGURES, fig_inputs, fig_tracking
from ubf_verify.reproduce import PAPER_RUNS
from ubf_verify.simulation import simulate

PDFTOPPM = shutil.which("pdftoppm")


@pytest.fixture(scope="module")
def pdf_run(tmp_path_factory):
    """One short ``reproduce`` in every format, PNG at 60 dpi, without titles."""
    out = tmp_path_factory.mktemp("pdf")
    res = CliRunner().invoke(app, ["reproduce", "--out", str(out), "--t-final", "3",
                                   "--format", "pdf,svg,png", "--dpi", "60",
                                   "--no-titles"])  # fmt: skip
    assert res.exit_code == 0, res.output
    return out


def test_reproduce_writes_five_vector_pdfs_that_render(pdf_run, tmp_path):
    pdfs = sorted(pdf_run.glob("*.pdf"))
    assert [p.stem for p in pdfs] == sorted(stem for stem, _ in FIGURES)
    for p in pdfs:
        data = p.read_bytes()
        assert data.startswith(b"%PDF")
        assert b"/Subtype /Image" not in data  # vector: no raster image inside
        if PDFTOPPM is None:
            continue
        res = subprocess.run([PDFTOPPM, "-r", "30", "-png", "-singlefile", str(p),
                              str(tmp_path / p.stem)], capture_output=True, timeout=60)  # fmt: skip
        assert res.returncode == 0, res.stderr
        assert (tmp_path / f"{p.stem}.png").stat().st_size > 1000
    if PDFTOPPM is None:
        pytest.skip("pdftoppm is not installed (Debian: poppler-utils): PDFs not rendered")


def test_readme_captions_say_what_untitled_figures_show(pdf_run):
    text = (pdf_run / "README.md").read_text()
    assert "![fig5_inputs](fig5_inputs.pdf)" in text and "*Fig. 5: control inputs tau*" in text
    # every figure in every format asked for, and nothing else beside metrics and README
    assert len(list(pdf_run.iterdir())) == 3 * len(FIGURES) + 2


def _png_size(path) -> tuple[int, int]:
    return struct.unpack(">II", path.read_bytes()[16:24])


@pytest.fixture(scope="module")
def trajs():
    return [simulate("paper", m, o, t_final=3.0, backend="fused") for m, o in PAPER_RUNS]


def test_dpi_sets_the_png_resolution_and_svg_is_written(pdf_run):
    width, _ = _png_size(pdf_run / "fig5_inputs.png")
    assert width == round(7.5 * 60)  # 7.5 in wide at 60 dpi
    assert (pdf_run / "fig5_inputs.svg").read_text().lstrip().startswith("<?xml")


def test_titles_are_optional(trajs):
    tr = trajs
    for stem, build in FIGURES:
        fig = build(tr, titles=False)
        assert fig._suptitle is None, stem
        plt.close(fig)


def test_notes_and_legends_stay_off_the_data(trajs):
    tr = trajs
    fig = fig_inputs(tr)
    assert all(not ax.texts for ax in fig.axes)  # the clipped-peak note is above the axes
    assert any("off the scale" in ax.get_title(loc="right") for ax in fig.axes)
    assert all(ax.get_legend() is None for ax in fig.axes) and fig.legends
    plt.close(fig)
    fig = fig_tracking(tr)
    labels = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert "end of a run" in labels and not any("(x:" in x for x in labels)
    plane, zoom = fig.axes[:2]
    # beside the plane, not over it: every run has its own trace in the error panel
    assert len([ln for ln in zoom.get_lines() if len(ln.get_xdata()) > 1]) == len(tr)
    plt.close(fig)


def test_a_bad_format_is_one_line_exit_2(tmp_path):
    res = CliRunner().invoke(app, ["reproduce", "--out", str(tmp_path / "x"), "--format", "jpg"])
    assert res.exit_code == 2
    assert "jpg" in res.output and "png, pdf, svg" in res.output and "Traceback" not in res.output
    assert not (tmp_path / "x").exists()
    res = CliRunner().invoke(app, ["compare", "--out", str(tmp_path / "y"), "--dpi", "5"])
    assert res.exit_code == 2 and "--dpi" in res.output


@pytest.mark.slow
def test_compare_pdf_figures_and_a_page_that_still_shows_them(tmp_path):
    res = CliRunner().invoke(app, ["compare", "--cases", "unconstrained", "--methods",
                                   "pbf,quadratic", "--out", str(tmp_path), "--t-final", "2",
                                   "--no-checks", "--format", "pdf"])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert len(list((tmp_path / "figures" / "unconstrained").glob("*.pdf"))) == 5
    md = (tmp_path / "report.md").read_text()
    links = [line for line in md.splitlines() if line.startswith("![")]
    assert links and all(line.endswith(".png)") for line in links), links
    page = (tmp_path / "report.html").read_text()
    assert "data:application/pdf" not in page and page.count("data:image/png;base64,") == len(links)
