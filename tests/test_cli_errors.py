"""Bad input, tried through the command line: one line, exit 2, no traceback, before any work.

Each class of failure a new user or an adversary can cause: malformed or clashing files, wrong
shapes and types, options a run would ignore, empty paths, unknown schemes and backends.
"""

from __future__ import annotations

import pytest

from agrosim.model import model_path
from clirun import assert_one_line_error, heavy_imports_of, run

GRID_FILES = {
    "vmax_mps = 'fast'\namax_ratio = 5.0\n": "vmax_mps = 'fast' must be a number",
    "vmax_mps = [[1.0, 2.0]]\namax_ratio = 5.0\n": "vmax_mps = [1.0, 2.0] must be a number",
    "vmax_mps = [1.0]\namax_ratio = 5.0\nstart_m = 0.5\n": "each point must be 3 numbers",
    "vmax_mps = [1.0]\namax_ratio = 5.0\nstart_m = [[0.5, 0.5]]\n": "each point must be 3",
    "vmax_mps = [1.0]\namax_ratio = 5.0\nstart_m = ['a', 'b', 'c']\n": "each point must be 3",
    "vmax_mps = [1.0]\namax_ratio = '5'\n": "amax_ratio = '5' must be a number",
    "vmax_mps = [1.0]\namax_ratio = 5.0\ntail_s = 'x'\n": "tail_s = 'x' must be a number",
    "vmax_mps = [1.0]\namax_ratio = 5.0\nengine = 3\n": "engine = 3 is unknown",
    "vmax_mps = [1.0]\namax_ratio = 5.0\nstart_m = []\n": "start_m needs at least one value",
    "vmax_mps = [true]\namax_ratio = 5.0\n": "vmax_mps = True must be a number",
    "vmax_mps = [1.0]\namax_ratio = 5.0\ndamper = ['absolute', 3]\n": "damper = 3 must be a name",
    "vmax_mps = [1.0]\namax_ratio = 5.0\nprofile = ['sine']\n": "profile = ['sine'] is unknown",
    "[vmax_mps]\na = 1\n": "vmax_mps = {'a': 1} must be a number",
    "vmax_mps = [1.0]\namax_mps2 = [5.0]\namax_ratio = 5.0\n": "give either amax values",
    "vmax_mps = [-1.0]\namax_ratio = 5.0\n": "vmax = -1.0 m/s is not allowed",
}


@pytest.mark.parametrize(("text", "needle"), GRID_FILES.items(), ids=range(len(GRID_FILES)))
def test_grid_values_of_the_wrong_type_or_shape(tmp_path, text, needle):
    f = tmp_path / "g.toml"
    f.write_text(text)
    line = assert_one_line_error(
        run("sweep", "--grid", str(f), "--out", str(tmp_path / "o")), needle
    )
    assert "g.toml" in line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("kind", ["scenario", "grid"])
def test_toml_that_is_not_utf8(tmp_path, kind):
    f = tmp_path / "bad.toml"
    f.write_bytes(b"\xff\xfevmax_mps = 1\n")
    args = ["simulate", "--scenario", str(f)] if kind == "scenario" else ["sweep", "--grid", str(f)]
    assert_one_line_error(run(*args, "--out", str(tmp_path / "o")), "is not UTF-8 text")


def test_scenario_file_naming_a_variant_and_a_label_runs_with_the_label(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('variant = "I"\nname = "my run"\ntail_s = 0.05\n')
    r = run("simulate", "--scenario", str(f))
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("variant my run ·")


SCHEDULERS = {
    "foo": "has no host",
    "tcp://": "has no host",
    "tcp://host:notaport": "has no valid port",
    "tcp://host:70000": "has no valid port",
    "xyz://host:1": "unknown scheme 'xyz'",
    "inproc://x": "unknown scheme 'inproc'",
    "tcp://[::1": "has no host",
    " ": "has no host",
}


@pytest.mark.parametrize(("address", "needle"), SCHEDULERS.items())
def test_malformed_scheduler_addresses(tmp_path, address, needle):
    r = run("sweep", "--vmax", "1", "--amax-ratio", "5", "--scheduler", address,
            "--out", str(tmp_path / "o"))  # fmt: skip
    assert_one_line_error(r, needle)


@pytest.mark.parametrize(
    ("heatmap", "needle"),
    [
        (["vmax_mps", "stiffness_nm_per_rad"], "'stiffness_nm_per_rad' is not swept"),
        (["vmax_mps", "bogus"], "'bogus' is not swept"),
        (["vmax_mps", "vmax_mps"], "two different parameters"),
    ],
)
def test_heatmap_parameter_is_checked_before_the_sweep_runs(tmp_path, heatmap, needle):
    r, heavy = heavy_imports_of(
        "sweep", "--vmax", "1", "2", "--amax-ratio", "5", "--payload", "0", "1",
        "--heatmap", *heatmap, "--out", str(tmp_path / "o"),
    )  # fmt: skip
    assert_one_line_error(r, needle)
    assert heavy == []  # nothing ran: not even MuJoCo was imported


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["simulate", "--variant", "I", "--out", ""], "--out '' is empty"),
        (["simulate", "--scenario", ""], "--scenario '' is empty"),
        (["sweep", "--grid", "", "--out", "x"], "--grid '' is empty"),
        (["--model", "", "simulate", "--variant", "I"], "--model '' is empty"),
        (["simulate", "--model", "", "--variant", "I"], "--model '' is empty"),
        (["simulate", "--variant", "I", "--tail", "nan"], "tail = nan s is not allowed"),
        (["simulate", "--variant", "I", "--timestep", "3e-4"], "must divide the 0.001 s"),
        (["simulate", "--variant", "I", "--timestep", "0"], "timestep = 0.0 s must be finite"),
        (["view", "--variant", "I", "--seconds", "-1"], "-1.0 s is not allowed"),
        (["sweep", "--vmax", "1", "--amax-ratio", "5", "--chunk-size", "0", "--out", "x"],
         "--chunk-size = 0 is not allowed"),
        (["sweep", "--vmax", "1", "--amax-ratio", "5", "--chunk-size", "-3", "--out", "x"],
         "--chunk-size = -3 is not allowed"),
        (["sweep", "--vmax", "1", "--amax-ratio", "5", "--threads", "0", "--out", "x"],
         "--threads = 0 is not allowed"),
        (["sweep", "--vmax", "1", "--amax-ratio", "5", "--threads", "1000", "--out", "x"],
         "--threads = 1000 is not allowed; use a whole number from 1 to"),
        (["sweep", "--vmax", "1", "--amax-ratio", "5", "--controller-mass-scale", "0",
          "--compensation", "feedforward", "--out", "x"],
         "controller mass scale = 0.0 (a ratio) is not allowed"),
        (["sweep", "--vmax", "1", "--amax-ratio", "5", "--controller-mass-scale", "0.9",
          "--out", "x"], "no effect with --compensation none"),
        (["simulate", "--variant", "I", "--feedback-gain", "2"],
         "--feedback-gain applies to --compensation feedback"),
        (["simulate", "--variant", "I", "--controller-stiffness-scale", "0.9"],
         "no effect with --compensation none"),
        (["sweep", "--vmax", "1", "--amax-ratio", "5", "--engine", "analytic", "--threads", "1",
          "--out", "x"], "--threads applies to mujoco and analytic-rk4"),
        (["sweep", "--vmax", "1", "--amax-ratio", "5", "--threads", "1", "--scheduler",
          "tcp://127.0.0.1:1", "--out", "x"], "the Dask workers choose their own"),
        (["simulate", "--variant", "I", "--max-memory", "lots"], "is not a size"),
        (["simulate", "--variant", "I", "--max-steps", "1.5"], "must be a whole number ≥ 1"),
        (["--model", "/nonexistent.xml", "reproduce", "--out", "x"],
         "model file '/nonexistent.xml' does not exist"),
        (["--model", "/tmp", "simulate", "--variant", "I"], "model '/tmp' is a folder"),
    ],
)  # fmt: skip
def test_argument_errors_are_one_line_before_any_heavy_import(tmp_path, args, needle):
    r, heavy = heavy_imports_of(*[a if a != "x" else str(tmp_path / "o") for a in args])
    assert_one_line_error(r, needle)
    assert heavy == [], heavy
    assert not (tmp_path / "o").exists()


def test_a_bad_limit_in_the_environment_is_one_line():
    r = run("simulate", "--variant", "I", AGROSIM_MAX_MEMORY="much")
    assert_one_line_error(r, "$AGROSIM_MAX_MEMORY: memory size 'much' is not a size")


def test_help_and_version_import_nothing_heavy():
    r, heavy = heavy_imports_of("--version")
    assert r.returncode == 0 and r.stdout.startswith("agrosim ") and heavy == []
    r, heavy = heavy_imports_of("simulate", "--help")
    assert r.returncode == 0 and "--max-memory" in r.stdout and heavy == []


def test_a_model_folder_is_named_as_a_folder(tmp_path):
    assert_one_line_error(run("--model", str(tmp_path), "reproduce", "--out", str(tmp_path / "o")),
                          "is a folder")  # fmt: skip


def test_a_broken_model_file_fails_before_any_stage_of_reproduce(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    r = run("--model", str(bad), "reproduce", "--out", str(tmp_path / "o"))
    assert_one_line_error(r, "is not valid MJCF")
    assert "reproduce:" not in r.stderr  # no progress bar was started
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("gl", "needle"),
    [
        ("bogus", "MUJOCO_GL = 'bogus' is not a value MuJoCo accepts"),
        ("disable", "is not an OpenGL"),
    ],
)
def test_bogus_mujoco_gl(tmp_path, gl, needle):
    r = run("render", "--variant", "I", "--out", str(tmp_path / "r"), MUJOCO_GL=gl)
    assert_one_line_error(r, needle)
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "args",
    [
        ["simulate", "--variant", "I"],
        ["modes", "--pose", "0.3", "1.2", "1.0"],
        ["validate", "--out", "{out}"],
        ["sweep", "--vmax", "1", "--amax-ratio", "5", "--out", "{out}"],
    ],
    ids=["simulate", "modes", "validate", "sweep"],
)
def test_a_mujoco_gl_mujoco_refuses_is_one_line_on_every_command(tmp_path, args):
    out = str(tmp_path / "o")
    r = run(*(a.format(out=out) for a in args), MUJOCO_GL="bogus")
    assert_one_line_error(r, "MUJOCO_GL = 'bogus' is not a value MuJoCo accepts")
    assert r.stdout == ""
    assert not (tmp_path / "o").exists()


def test_a_gl_backend_that_needs_a_missing_display(tmp_path):
    r = run("render", "--variant", "I", "--out", str(tmp_path / "r"), MUJOCO_GL="glfw", DISPLAY="")
    assert_one_line_error(r, "MUJOCO_GL = 'glfw' cannot render here (no DISPLAY is set)")


def test_viewer_on_a_display_that_does_not_answer_is_one_line_before_simulating():
    r = run("view", "--variant", "II", "--seconds", "1", DISPLAY=":77")
    line = assert_one_line_error(r, "cannot open the display ':77'")
    assert "viewer opened" not in r.stdout + line


@pytest.mark.parametrize("traceback", [False, True])
def test_a_bug_is_one_line_with_the_traceback_on_request(traceback):
    import subprocess
    import sys

    from clirun import env

    script = (
        "import sys, agrosim.cli as cli\n"
        "def broken(a):\n    raise ValueError('a bug')\n"
        "orig = cli.build_parser\n"
        "def build():\n"
        "    parser = orig()\n"
        "    parser._subparsers._group_actions[0].choices['simulate'].set_defaults(func=broken)\n"
        "    return parser\n"
        "cli.build_parser = build\n"
        "sys.exit(cli.main(['simulate', '--variant', 'I']))\n"
    )
    extra = {"AGROSIM_TRACEBACK": "1"} if traceback else {}
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       env=env(**extra), check=False)  # fmt: skip
    assert r.returncode == 70, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("agrosim: internal error: ValueError: a bug"), last
    assert ("Traceback" in r.stderr) is traceback


# --- Messages ------------------------------------------------------------------------------------


def test_columns_stay_apart_above_a_metre():
    r = run("simulate", "--variant", "III", "--stiffness", "1")
    assert r.returncode == 0, r.stderr
    rows = r.stdout.splitlines()[2:5]
    assert any(abs(float(x)) > 1000 for row in rows for x in row.split()[-3:])  # metres of error
    for row in rows:
        assert len([float(v) for v in row.split()[-3:]]) == 3  # three numbers, never run together


def test_one_case_is_one_case(tmp_path):
    r = run("sweep", "--vmax", "1", "--amax-ratio", "5", "--tail", "0.05", "--out",
            str(tmp_path / "o"), "--quiet")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "sweep: 1 case on mujoco" in r.stdout


def test_zero_damping_is_accepted_and_both_readings_agree(tmp_path):
    outs = []
    for damper in ("absolute", "relative"):
        r = run("simulate", "--variant", "III", "--damping-coefficient", "0", "--damper", damper,
                "--compensation", "feedforward", "--tail", "0.1")  # fmt: skip
        assert r.returncode == 0, r.stderr
        outs.append(r.stdout.splitlines()[1:])
    assert outs[0] == outs[1]  # with c = 0 the readings are the same drive


def test_broken_pipe_ends_quietly():
    import subprocess
    import sys

    from clirun import env

    p = subprocess.run(
        f"{sys.executable} -m agrosim simulate --variant I --tail 0.05 | true",
        shell=True, capture_output=True, text=True, env=env(), check=False,
    )  # fmt: skip
    assert p.stderr == "", p.stderr  # no "Broken pipe", no "Exception ignored"


def test_model_given_after_the_command_is_the_same_as_before_it(tmp_path):
    soft = tmp_path / "soft.xml"
    soft.write_text(
        model_path().read_text().replace('<position kp="25000"/>', '<position kp="12500"/>')
    )
    before = run("--model", str(soft), "simulate", "--variant", "I", "--tail", "0.05")
    after = run("simulate", "--variant", "I", "--tail", "0.05", "--model", str(soft))
    default = run("simulate", "--variant", "I", "--tail", "0.05")
    assert before.returncode == after.returncode == 0, (before.stderr, after.stderr)
    assert before.stdout == after.stdout != default.stdout


def test_the_controllers_model_error_applies_to_a_shaper_alone():
    r = run("simulate", "--variant", "I", "--shaper", "zv", "--controller-stiffness-scale", "0.9",
            "--tail", "0.05")  # fmt: skip
    assert r.returncode == 0, r.stderr
