"""``ceng2mi diagnose`` and the diagnosis ``ceng2mi compare`` prints, run as a user runs them."""

import json
import subprocess

import matplotlib.image
import pytest

from ceng2mi.compare.image_diff import LABEL_HEIGHT
from ceng2mi.compare.native_runner import run_native
from ceng2mi.diagnose.catalogue import CATALOGUE
from ceng2mi.diagnose.probes import probe_scenes
from ceng2mi.imageio import write_ppm
from render_helpers import REPO

SHADING = REPO / "scenes" / "probes" / "shading.txt"


def run(cmd, *args, cwd=None):
    return subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def ambient_missing():
    exe = REPO / "build" / "mistakes" / "Raytracer-ambient-missing"
    subprocess.run(["make", "-s", "-C", str(REPO), str(exe.relative_to(REPO))], check=True)
    return exe


def test_list_prints_every_mistake_with_its_engine(ceng2mi_cmd):
    proc = run(ceng2mi_cmd, "diagnose", "--list")
    assert proc.returncode == 0, proc.stderr
    rows = {line.split()[0]: line.split()[1] for line in proc.stdout.splitlines()
            if line.split() and line.split()[0] in CATALOGUE}
    assert rows == {m.id: m.engine for m in CATALOGUE.values()}
    assert "rule: Output:" in proc.stdout and "fix: " in proc.stdout


def test_invalid_scene_exits_2_with_file_and_line(ceng2mi_cmd, tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text(SHADING.read_text().replace("#AmbientLight\n30 30 30", "#AmbientLight\n30 x 30"))
    report = tmp_path / "report"
    proc = run(ceng2mi_cmd, "diagnose", bad, "--report", report)
    assert proc.returncode == 2
    line = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(line) == 1 and line[0].startswith(f"{bad}:") and "Traceback" not in proc.stderr
    assert not report.exists()


@pytest.mark.slow  # the search over the probe suite (6-19 s cold)
def test_given_image_json_and_report(ceng2mi_cmd, tmp_path, ambient_missing):
    image = tmp_path / "student.ppm"
    write_ppm(image, run_native(ambient_missing, SHADING).image)
    report = tmp_path / "report"
    proc = run(ceng2mi_cmd, "diagnose", SHADING, "--image", image, "--json", "--report", report)
    assert proc.returncode == 1, proc.stderr
    data = json.loads(proc.stdout)
    assert data["mistakes"] == ["ambient-missing"]
    (scene,) = data["scenes"]
    (finding,) = scene["mistakes"]
    assert finding["id"] == "ambient-missing"
    assert finding["pixels_explained"] == scene["differing"] - scene["unexplained"]
    assert finding["share"] == pytest.approx(finding["pixels_explained"] / scene["differing"])
    saved = json.loads((report / "diagnosis.json").read_text())
    (png,) = saved["scenes"][0]["files"]
    picture = matplotlib.image.imread(report / png)
    # Title band, label band, then four panels of the 160x120 probe (scaled 2x: >= 240 wide).
    assert picture.shape[0] == 2 * LABEL_HEIGHT + 240 and picture.shape[1] > 4 * 320


@pytest.mark.slow  # the search over the probe suite (6-19 s cold)
def test_probe_suite_table_for_a_tracer(ceng2mi_cmd, ambient_missing):
    proc = run(ceng2mi_cmd, "diagnose", "--probes", "--native", ambient_missing, "--threads", "1")
    assert proc.returncode == 1, proc.stderr
    assert "shading.txt" in proc.stdout and "ambient-missing" in proc.stdout
    summary = proc.stdout[proc.stdout.index("\nsummary"):]
    assert summary.splitlines()[2].startswith("ambient-missing (")
    assert CATALOGUE["ambient-missing"].fix in summary
    probes = len(probe_scenes())
    assert f"[{probes}/{probes}]" in proc.stderr  # progress


def test_correct_tracer_exits_0(ceng2mi_cmd, raytracer):
    proc = run(ceng2mi_cmd, "diagnose", "--native", raytracer, SHADING, "--threads", "1")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "no mistake found" in proc.stdout


def test_compare_prints_the_diagnosis_under_a_failing_scene(ceng2mi_cmd, ambient_missing):
    proc = run(ceng2mi_cmd, "compare", SHADING, "--native", ambient_missing, "--threads", "1")
    assert proc.returncode == 1
    after = proc.stdout[proc.stdout.index("FAIL"):]
    assert "diagnosis:" in after and "ambient-missing" in after
    quiet = run(ceng2mi_cmd, "compare", SHADING, "--native", ambient_missing, "--no-diagnose")
    assert "diagnosis:" not in quiet.stdout


def test_a_report_folder_that_cannot_be_made_is_one_line_exit_2(ceng2mi_cmd, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    report = blocker / "report"
    proc = run(ceng2mi_cmd, "diagnose", SHADING, "--report", report)
    assert proc.returncode == 2
    assert proc.stderr.strip() == \
        f"ceng2mi: --report {report}: cannot create the folder: Not a directory"


def test_checkup_for_a_tracer_names_rules_with_pictures(ceng2mi_cmd, ambient_missing, tmp_path):
    report = tmp_path / "report"
    proc = run(ceng2mi_cmd, "diagnose", "--native", ambient_missing, "--json", "--report", report)
    assert proc.returncode == 1, proc.stderr
    findings = json.loads(proc.stdout)["checkup"]["findings"]
    assert [(f["rule"], f["mistake"]) for f in findings] == [("ambient", "ambient-missing")]
    assert "ka * Ia" in findings[0]["sentence"]
    saved = json.loads((report / "diagnosis.json").read_text())
    (finding,) = saved["checkup"]["findings"]
    picture = matplotlib.image.imread(report / finding["measured"]["picture"])
    # Title band, label band, three panels (the probe's name and your image, ours, the
    # differing pixels) of a 32x32 probe scaled to >= 240 wide.
    assert picture.shape[0] == 2 * LABEL_HEIGHT + 256 and picture.shape[1] >= 3 * 256


def test_checkup_of_the_correct_tracer_names_nothing(ceng2mi_cmd, raytracer):
    proc = run(ceng2mi_cmd, "diagnose", "--native", raytracer)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "every rule measured as RULES.md says" in proc.stdout


@pytest.mark.slow  # the search over the probe suite (6-19 s cold)
def test_values_above_maxval_are_the_missing_clamp_and_the_clamped_image_is_diagnosed(
        ceng2mi_cmd, raytracer, tmp_path):
    from compare_scenes import BRIGHT_SPHERE, write_scene

    scene = write_scene(tmp_path, "bright", BRIGHT_SPHERE)
    over = int((run_native(raytracer, scene).image == 255).sum())  # the fake writes 529 there
    fake = REPO / "tests" / "fake_tracers" / "unclamped_p3.sh"
    proc = run(ceng2mi_cmd, "diagnose", scene, "--native", fake, "--json", "--no-inputs")
    assert proc.returncode == 1, proc.stdout + proc.stderr  # a mistake shows
    (d,) = json.loads(proc.stdout)["scenes"]
    assert d["verdict"] == "explained" and d["differing"] == 0
    assert d["output_file"]["over_maxval"] == over and d["output_file"]["largest"] == 529
    report = tmp_path / "report"
    proc = run(ceng2mi_cmd, "diagnose", scene, "--native", fake, "--no-inputs", "--report", report)
    assert "3072 pixels differ: explained" in proc.stdout
    (row,) = json.loads((report / "diagnosis.json").read_text())["scenes"]
    assert row["files"] == ["bright-unclamped.png"]
    assert matplotlib.image.imread(report / "bright-unclamped.png").shape[1] >= 2 * 64
    assert (f"  output: your P3 file has {over} channel values above the maxval 255 (the "
            f"largest is 529)") in proc.stdout
