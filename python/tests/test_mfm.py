"""pytest suite of the Python module (run by ./build.sh test through ctest: python_pytest)."""

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mfm
import mfm.plots
import mfm.protocol

APPS = Path(os.environ.get("MFM_TEST_APPS_DIR", ""))


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "scenario"
    mfm.simulate_scenario(out, seed=1)
    return out


@pytest.fixture(scope="module")
def survey_map(scenario):
    return mfm.protocol.survey_map(scenario)


def test_version_is_the_librarys():
    cmake = (Path(__file__).parents[2] / "CMakeLists.txt").read_text()
    assert f"project(mfm VERSION {mfm.__version__}" in cmake


def test_recording_streams_are_arrays(scenario):
    rec = mfm.read_recording(scenario / "tests" / "pixel2_walk1")
    for stream in (rec.acc, rec.gyro, rec.mag):
        assert stream.ndim == 2 and stream.shape[1] == 4 and stream.shape[0] > 1000
        assert np.all(np.diff(stream[:, 0]) > 0)
    assert rec.truth.shape[1] == 8
    # The accelerometer holds gravity: its mean norm is near 9.8 m/s^2.
    assert abs(np.mean(np.linalg.norm(rec.acc[:, 1:], axis=1)) - 9.8) < 0.5


def test_a_bad_file_is_an_input_error_naming_file_line_and_field(scenario, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(scenario / "tests" / "pixel2_walk1", bad)
    lines = (bad / "acc.csv").read_text().splitlines()
    fields = lines[2].split(",")
    fields[1] = "abc"
    lines[2] = ",".join(fields)
    (bad / "acc.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(mfm.InputError, match=r"acc\.csv:3: field") as err:
        mfm.read_recording(bad)
    assert isinstance(err.value, ValueError)


def test_bad_options_are_value_errors(scenario, survey_map):
    rec = mfm.read_recording(scenario / "tests" / "pixel2_walk1")
    with pytest.raises(ValueError, match="mode"):
        mfm.locate(rec, survey_map, mode="nearest")
    with pytest.raises(ValueError, match="needs a map"):
        mfm.locate(rec, mode="amfm-pdr", init=(0, 0))
    with pytest.raises(ValueError, match="init"):
        mfm.locate(rec, survey_map, init=(0, float("nan")))
    with pytest.raises(ValueError, match="bias"):
        mfm.build_map([scenario / "survey"], bias="guess")
    res = mfm.locate(rec, mode="pdr", init=(0, 0))
    assert mfm.position_errors(res, rec)["reference"] == "truth"  # auto: a simulated walk has its truth
    with pytest.raises(RuntimeError, match="walk1: no landmarks.csv"):
        mfm.position_errors(res, rec, "landmarks", recording_label="walk1")
    with pytest.raises(ValueError, match="reference"):
        mfm.position_errors(res, rec, "gps")


def test_map_arrays_and_round_trip(survey_map, tmp_path):
    m = survey_map
    f, valid = m.field_n_uT, m.valid
    assert f.shape == (m.ny, m.nx, 3) and valid.shape == (m.ny, m.nx)
    assert valid.sum() > 0.3 * valid.size
    assert np.isfinite(f[valid]).all() and np.isnan(f[~valid]).all()
    # The Earth's field: 20-70 uT in magnitude on every valid cell.
    mag = np.linalg.norm(f[valid], axis=1)
    assert mag.min() > 20 and mag.max() < 70
    m.write(tmp_path / "map.json")
    with pytest.raises(RuntimeError):
        m.write(tmp_path / "map.json")  # exists, no overwrite
    back = mfm.read_map(tmp_path / "map.json")
    assert back.extent == m.extent
    np.testing.assert_array_equal(back.valid, valid)
    np.testing.assert_allclose(back.field_n_uT[valid], f[valid], atol=1e-6)


@pytest.mark.skipif(not (APPS / "mfm_locate").exists(), reason="the command-line tools are not built beside")
def test_locate_is_mfm_locate(scenario, survey_map, tmp_path):
    """The module runs what the tool runs: the same trajectory from the same options."""
    walk = scenario / "tests" / "mi8_walk1"
    rec = mfm.read_recording(walk)
    t0, x, y, h = mfm.true_start(rec, 4.0)
    res = mfm.locate(rec, survey_map, init=(x, y, h), init_time=t0)
    survey_map.write(tmp_path / "map.json")
    out = tmp_path / "t.csv"
    subprocess.run([str(APPS / "mfm_locate"), str(walk), "--map", str(tmp_path / "map.json"), "--init",
                    f"{x!r},{y!r},{h!r}", "--init-time", repr(t0), "--out", str(out)], check=True, capture_output=True)
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(res["t_s"])
    cli = np.array([[float(r["t_s"]), float(r["x_m"]), float(r["y_m"])] for r in rows])
    np.testing.assert_allclose(cli[:, 0], res["t_s"], atol=1e-6)
    np.testing.assert_allclose(cli[:, 1:], res["xy_m"], atol=1e-3)  # the CSV's precision
    assert res["fixes"] > 0 and res["heading_source"] == "caller"


def test_table3_matching_beats_the_pdr(scenario, survey_map):
    rows = mfm.protocol.table3(scenario, survey_map, modes=("pdr", "amfm-pdr"), walks=["pixel2_walk1", "mi8_walk1"])
    for walk, r in rows.items():
        assert r["amfm-pdr"] < 1.2, walk
        assert r["amfm-pdr"] < r["pdr"], walk
    text = mfm.protocol.format_table(rows, ("pdr", "amfm-pdr"))
    assert "| pixel2_walk1 |" in text and "mean of RMS" in text


def test_figures_are_written(scenario, survey_map, tmp_path):
    rec = mfm.read_recording(scenario / "tests" / "pixel2_walk1")
    t0, x, y, h = mfm.true_start(rec, 4.0)
    res = {mode: mfm.locate(rec, survey_map, mode=mode, init=(x, y, h), init_time=t0) for mode in ("pdr", "amfm-pdr")}
    errors = {mode: mfm.position_errors(r, rec, "truth", 4.0)["error_m"] for mode, r in res.items()}
    figs = [
        mfm.plots.map_panels(survey_map, "survey map", tmp_path / "map.png"),
        mfm.plots.trajectories(survey_map, res, rec, "pixel2_walk1", tmp_path / "traj.png"),
        mfm.plots.error_cdf(errors, "pixel2_walk1", tmp_path / "cdf.png"),
    ]
    assert len(figs[0].axes) >= 4
    for name in ("map.png", "traj.png", "cdf.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10000, name
    # The CDF's last step reaches 1 and its label carries the library's RMS.
    line = figs[2].axes[0].lines[1]
    assert line.get_ydata()[-1] == pytest.approx(1.0)
    assert f"{mfm.error_stats(errors['amfm-pdr'])['rms']:.2f}" in line.get_label()


def _cli(*args):
    """python -m mfm ARGS: (exit code, stderr)."""
    r = subprocess.run([sys.executable, "-m", "mfm", *map(str, args)], capture_output=True, text=True)
    return r.returncode, r.stderr


def _is_png(path):
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_gp_map_draws_its_predictive_sd(scenario):
    gp = mfm.build_map([scenario / "tests" / "mi8_walk1"], poses="truth", bias="zero", field_model="gp")
    assert np.isfinite(gp.field_sd_uT[gp.valid]).all()
    assert len(mfm.plots.map_panels(gp).axes) == 2 * 5  # five panels, each with its colour bar


def test_cli_draws_maps_all_or_nothing(scenario, survey_map, tmp_path):
    survey_map.write(tmp_path / "map.json")
    png = tmp_path / "map.png"
    assert _cli("map", tmp_path / "map.json", "--png", png) == (0, "")
    assert _is_png(png)
    code, err = _cli("map", tmp_path / "map.json", "--png", png)  # exists, no --force
    assert code == 1 and "already exists" in err and err.count("\n") == 1
    assert _cli("map", tmp_path / "map.json", "--png", png, "--force", "--title", "t")[0] == 0
    # Never an input, never a file of another kind, with --force or not.
    before = (tmp_path / "map.json").read_bytes()
    code, err = _cli("map", tmp_path / "map.json", "--png", tmp_path / "map.json", "--force")
    assert code == 1 and "is an input" in err
    (tmp_path / "notes.png").write_text("a user's notes\n")
    code, err = _cli("map", tmp_path / "map.json", "--png", tmp_path / "notes.png", "--force")
    assert code == 1 and "not a PNG" in err
    assert (tmp_path / "map.json").read_bytes() == before
    assert (tmp_path / "notes.png").read_text() == "a user's notes\n"
    # A bad map: one line naming the file, and nothing written.
    (tmp_path / "broken.json").write_text('{"format": "mfm-map"}\n')
    code, err = _cli("map", tmp_path / "broken.json", "--png", tmp_path / "b.png")
    assert code == 1 and "broken.json:0: field" in err and err.count("\n") == 1
    assert not (tmp_path / "b.png").exists()
    assert _cli("map", tmp_path / "map.json")[0] == 2  # --png is required
    # The difference of the survey's map against the true field.
    assert _cli("diff", scenario / "truth_map.json", tmp_path / "map.json", "--png", tmp_path / "diff.png") == (0, "")
    assert _is_png(tmp_path / "diff.png")
    assert not list(tmp_path.glob("*.tmp.*"))  # no temporaries left


def test_cli_draws_walks_and_their_cdf_or_nothing(scenario, survey_map, tmp_path):
    walk = scenario / "tests" / "pixel2_walk1"
    rec = mfm.read_recording(walk)
    t0, x, y, h = mfm.true_start(rec, 4.0)
    res = mfm.locate(rec, survey_map, init=(x, y, h), init_time=t0)
    csv_path = tmp_path / "t.csv"
    with open(csv_path, "w") as fh:
        fh.write("t_s,x_m,y_m\n")
        for t, (px, py) in zip(res["t_s"], res["xy_m"]):
            fh.write(f"{float(t)!r},{float(px)!r},{float(py)!r}\n")
    back = mfm.read_trajectory(csv_path)
    np.testing.assert_array_equal(back["xy_m"], res["xy_m"])
    survey_map.write(tmp_path / "map.json")
    plots = tmp_path / "plots"
    assert _cli("traj", "--rec", walk, "--traj", csv_path, "--map", tmp_path / "map.json", "--plot-dir", plots,
                "--start", 4) == (0, "")
    assert _is_png(plots / "pixel2_walk1.png") and _is_png(plots / "cdf.png")
    # A second walk that cannot be read (its truth.csv is gone) fails the command: no picture of
    # the first walk either, and no plot directory.
    bare = tmp_path / "bare"
    shutil.copytree(walk, bare)
    (bare / "truth.csv").unlink()
    out2 = tmp_path / "plots2"
    code, err = _cli("traj", "--rec", walk, "--traj", csv_path, "--rec", bare, "--traj", csv_path,
                     "--reference", "truth", "--plot-dir", out2)
    assert code == 1 and err.count("\n") == 1
    assert not out2.exists()
    assert _cli("traj", "--rec", walk, "--plot-dir", out2)[0] == 2  # --traj is required
