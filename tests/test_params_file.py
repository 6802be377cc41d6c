"""Parameter files and presets: read back exactly, refused in one line, used by every command."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from quadsym import params_file, presets, vehicle_check
from quadsym.params import ControllerConfig, Gains, Params, Scenario, Vehicle
from quadsym.validation import ParameterError


def run_cli(*args, cwd=None):
    res = subprocess.run([sys.executable, "-m", "quadsym.cli", *map(str, args)], cwd=cwd,
                         capture_output=True, text=True, timeout=600)
    return res.returncode, res.stdout, res.stderr


def test_a_written_file_reads_back_to_the_same_params(tmp_path):
    p = Params(vehicle=Vehicle(m=1.25, J=((0.01, 0.001, 0.0), (0.001, 0.012, 0.0), (0.0, 0.0, 0.02)),
                               b=4.1e-5, omega_max=512.5),
               gains=Gains(alpha_1=0.6, beta_2=9.69), config=ControllerConfig(rate_hz=500.0),
               scenario=Scenario(references=((0.0, (1.0, -1.0, -2.0)),), duration=12.5))
    path = p.to_toml(tmp_path / "v.toml")
    assert Params.from_toml(path) == p
    text = path.read_text()
    for table in ("[vehicle]", "[gains]", "[config]", "[scenario]"):
        assert table in text
    assert "# kg: mass" in text and "# Hz: controller sample rate" in text   # units in comments
    # alpha_2 follows alpha_1 (Theorem 1): written as a comment, so a new alpha_1 is accepted
    edited = text.replace("alpha_1 = 0.6", "alpha_1 = 0.8")
    (tmp_path / "e.toml").write_text(edited)
    assert Params.from_toml(tmp_path / "e.toml").gains.alpha_2 == Gains.theorem1_alpha_2(0.8)


def test_a_missing_key_takes_the_default(tmp_path):
    (tmp_path / "v.toml").write_text("[vehicle]\nm = 0.5\n")
    p = Params.from_toml(tmp_path / "v.toml")
    assert p.vehicle.m == 0.5 and p.vehicle.b == Vehicle().b and p.gains == Gains()


@pytest.mark.parametrize("name", presets.names())
def test_every_preset_reads_and_cites_its_sources(name):
    p = presets.load(name)
    text = presets.path(name).read_text()
    assert presets.description(name)
    if name != "paper":
        for key in ("m", "J", "b", "kappa", "d", "omega_max"):
            line = text.split(f"\n{key} = ", 1)[0].rsplit("\n", 1)[-1]
            assert line.startswith("# source: "), f"{name}: vehicle.{key} has no source line"
    # the static designer's checks pass (the flights are checked through the CLI below)
    failures, _ = vehicle_check.findings(p)
    assert failures == []
    assert params_file.load(presets.path(name))[0] == p


def test_the_paper_preset_is_the_default():
    assert presets.load("paper") == Params() and presets.names()[0] == "paper"


def test_an_unknown_preset_names_the_known_ones():
    with pytest.raises(ParameterError, match="crazyflie2"):
        presets.path("crazyfly")


BAD = {
    "syntax": ("[vehicle]\nm = = 1\n", "is not valid TOML"),
    "unknown table": ("[vehicel]\nm = 1.0\n", "unknown table or key 'vehicel'"),
    "unknown key": ("[vehicle]\nmass = 1.0\n", "[vehicle] mass: unknown key"),
    "wrong type": ('[gains]\nbeta_2 = "five"\n', "[gains] beta_2: Gains.beta_2 = 'five' must be a real number"),
    "rejected value": ("[vehicle]\nm = -1.0\n", "[vehicle] m: Vehicle.m = -1.0 must be > 0"),
    "bool for a number": ("[config]\nrate_hz = true\n", "[config] rate_hz: ControllerConfig.rate_hz = True"),
    "across tables": ("[gains]\nK_p = [4.2, 4.5, 6.5]\n", "K_pz + K_dz = 10.3 must be < g"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_file_is_refused_in_one_line_naming_file_table_key_value(tmp_path, case):
    text, expected = BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ParameterError) as info:
        params_file.load(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(path)) and expected in message, message


def test_a_missing_file_says_how_to_make_one(tmp_path):
    with pytest.raises(ParameterError, match="no such parameter file.*quadsym params write"):
        params_file.load(tmp_path / "none.toml")


@pytest.mark.slow
@pytest.mark.parametrize("case", ["missing", "syntax", "unknown key", "wrong type", "rejected value"])
def test_the_cli_refuses_a_bad_file_with_exit_2_and_writes_nothing(tmp_path, case):
    path = tmp_path / "bad.toml"
    if case != "missing":
        path.write_text(BAD[case][0])
    out = tmp_path / "run.csv"
    rc, stdout, stderr = run_cli("simulate", "--params", path, "--out", out, "--duration", "0.1")
    assert rc == 2, (stdout, stderr)
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0], stderr
    assert not out.exists() and list(tmp_path.iterdir()) == ([path] if case != "missing" else [])


@pytest.mark.slow
def test_params_list_write_show(tmp_path):
    rc, out, err = run_cli("params", "list")
    assert rc == 0 and [line.split()[0] for line in out.splitlines()] == presets.names()
    rc, out, err = run_cli("params", "write", tmp_path / "cf.toml", "--preset", "crazyflie2")
    assert rc == 0, err
    assert params_file.load(tmp_path / "cf.toml")[0] == presets.load("crazyflie2")
    rc, out, err = run_cli("params", "show", tmp_path / "cf.toml")
    v = presets.load("crazyflie2").vehicle
    assert rc == 0, err
    assert f"{math.sqrt(v.m * v.g / (4 * v.b)):.5g} rad/s" in out        # hover rotor speed
    assert f"{4 * v.b * v.omega_max ** 2 / (v.m * v.g):.3g}" in out      # thrust to weight
    assert "| roll |" in out and "K_pz + K_dz" in out


@pytest.mark.slow
@pytest.mark.parametrize("name", presets.names())
def test_every_preset_passes_params_check(name):
    rc, out, err = run_cli("params", "check", "--preset", name)
    assert rc == 0, out + err
    assert out.count("converged") == 2 and "NOT converged" not in out


@pytest.mark.slow
def test_an_underpowered_vehicle_fails_params_check_naming_axis_and_numbers(tmp_path):
    # the paper's vehicle with rotors that barely lift it (thrust to weight 1.1)
    v = Vehicle()
    w_max = math.sqrt(1.1 * v.m * v.g / (4 * v.b))
    (tmp_path / "weak.toml").write_text(f"[vehicle]\nomega_max = {w_max!r}\n")
    rc, out, err = run_cli("params", "check", tmp_path / "weak.toml")
    assert rc == 1, out + err
    assert "cannot fly: thrust: the saturated law (16), (26) can ask for" in err
    assert "cannot fly: roll (ft): the manoeuvre asks for a torque of" in err, err
    assert "N m, the rotors give at most" in err


def _edited_file(tmp_path):
    """The paper's file with a new mass, inertia, lift coefficient and frame (X)."""
    rc, out, err = run_cli("params", "write", tmp_path / "v.toml")
    assert rc == 0, err
    text = (tmp_path / "v.toml").read_text()
    text = text.replace("\nm = 0.468 ", "\nm = 0.9 ").replace("\nb = 2.9e-05 ", "\nb = 4e-05 ")
    text = text.replace('\nframe = "plus" ', '\nframe = "x" ')
    text = text.replace("J = [[0.0049, 0.0, 0.0], [0.0, 0.0049, 0.0], [0.0, 0.0, 0.0088]]",
                        "J = [[0.0098, 0.0, 0.0], [0.0, 0.007, 0.0], [0.0, 0.0, 0.0176]]")
    (tmp_path / "v.toml").write_text(text)
    p = Params.from_toml(tmp_path / "v.toml")
    assert (p.vehicle.m, p.vehicle.b, p.vehicle.J[1][1], p.vehicle.frame) == (0.9, 4e-05, 0.007, "x")
    return tmp_path / "v.toml", p


@pytest.mark.slow
def test_simulate_linearize_and_export_fly_the_files_vehicle(tmp_path):
    path, p = _edited_file(tmp_path)
    v = p.vehicle
    hover = math.sqrt(v.m * v.g / (4 * v.b))
    # simulate: at the end of the manoeuvre the rotors hold the new vehicle at hover
    rc, out, err = run_cli("simulate", "--controller", "pd", "--params", path,
                           "--out", tmp_path / "s.csv")       # PD: converges to 1e-13 m
    assert rc == 0, err
    data = np.genfromtxt(tmp_path / "s.csv", delimiter=",", names=True)
    w_end = np.array([data[n][-1] for n in ("w1", "w2", "w3", "w4")])
    np.testing.assert_allclose(w_end, hover, rtol=1e-6)
    # linearize: B at hover, by hand from (3), (7), (10) with the new m, b, d and inertia
    rc, out, err = run_cli("linearize", "--controller", "pd", "--params", path, "--no-plots",
                           "--out-dir", tmp_path / "lin")
    assert rc == 0, err
    lin = json.loads((tmp_path / "lin" / "linearize.json").read_text())
    B = np.array(lin["B"])
    names = lin["state_names"]
    Jd = np.diag(np.array(v.J))
    np.testing.assert_allclose(B[names.index("vz")], -2 * v.b * hover / v.m, rtol=1e-12)
    # X frame: rotors 1-4 front right, front left, back left, back right at d/sqrt(2)
    a = v.d / math.sqrt(2)
    np.testing.assert_allclose(B[names.index("wx")], 2 * a * v.b * hover / Jd[0] * np.array([-1, 1, 1, -1]),
                               rtol=1e-12)
    np.testing.assert_allclose(B[names.index("wy")], 2 * a * v.b * hover / Jd[1] * np.array([1, 1, -1, -1]),
                               rtol=1e-12)
    k = 2 * v.kappa * hover / Jd[2]
    np.testing.assert_allclose(B[names.index("wz")], [k, -k, k, -k], rtol=1e-12)
    manifest = json.loads((tmp_path / "lin" / "manifest.json").read_text())
    import hashlib
    assert manifest["arguments"]["params"]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert manifest["arguments"]["params"]["resolved"]["vehicle"]["m"] == 0.9
    # export-c: the file's values are the struct's defaults; its hover command is sqrt(m g/4b)
    rc, out, err = run_cli("export-c", "--params", path, "--out-dir", tmp_path / "c")
    assert rc == 0, err
    from quadsym_codegen.build import CController
    from quadsym_codegen.export import load_export
    ctrl = CController(load_export(tmp_path / "c"), build_dir=tmp_path / "b")
    ctrl.init()
    ref = np.array([1.0, -2.0, -3.0])
    state = np.r_[ref, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0]
    for _ in range(5):
        rc, w = ctrl.step(state, ref)
        assert rc == 0
    np.testing.assert_allclose(w, hover, rtol=1e-9)


@pytest.mark.slow
def test_a_typed_flag_overrides_the_file_and_says_so(tmp_path):
    path, _ = _edited_file(tmp_path)
    rc, out, err = run_cli("simulate", "--params", path, "--rate", "500", "--duration", "0.5",
                           "--out", tmp_path / "s.csv")
    assert rc == 0, err
    assert f"scenario.duration = 0.5, config.rate_hz = 500.0 from the command line override {path}" in out
    t = np.genfromtxt(tmp_path / "s.csv", delimiter=",", names=True)["t"]
    assert t.size == 250 and t[1] == pytest.approx(0.002)


@pytest.mark.slow
def test_without_a_file_simulate_writes_todays_csv_byte_for_byte(tmp_path):
    a = tmp_path / "a.csv"
    b = tmp_path / "b.csv"
    assert run_cli("simulate", "--duration", "2", "--out", a)[0] == 0
    assert run_cli("simulate", "--duration", "2", "--preset", "paper", "--out", b)[0] == 0
    from quadsym.simulation import simulate
    simulate(duration=2.0).to_csv(tmp_path / "api.csv")
    assert a.read_bytes() == b.read_bytes() == (tmp_path / "api.csv").read_bytes()


@pytest.mark.slow
def test_a_campaign_flies_the_presets_vehicle(tmp_path):
    rc, out, err = run_cli("campaign", "-n", "4", "--knob", "mass=0.1", "--preset", "crazyflie2",
                           "--duration", "4", "--hold", "1", "--workers", "1", "--no-plots", "--quiet",
                           "--out-dir", tmp_path / "c")
    assert rc == 0, err
    summary = json.loads((tmp_path / "c" / "summary.json").read_text())
    cf = presets.load("crazyflie2")
    assert summary["spec"]["vehicle"]["m"] == cf.vehicle.m
    assert summary["spec"]["gains"]["K_p"] == list(cf.gains.K_p)
    manifest = json.loads((tmp_path / "c" / "manifest.json").read_text())
    assert manifest["arguments"]["params_record"]["preset"] == "crazyflie2"


@pytest.mark.slow
def test_lyapunov_checks_the_files_gains_and_a_flag_overrides_one(tmp_path):
    (tmp_path / "g.toml").write_text("[gains]\nbeta_1 = 7.0\nbeta_2 = 9.69\n")
    rc, out, err = run_cli("lyapunov", "--params", tmp_path / "g.toml", "--beta-1", "6.5",
                           "--states-per-domain", "2000", "--starts", "2", "--lemma2-duration", "2",
                           "--duration", "4", "--no-plots", "--out-dir", tmp_path / "o")
    assert rc == 1, err            # (51) is refuted at e0 = -1 for any gains
    assert "verdicts:" in out
    assert f"gains.beta_1 = 6.5 from the command line override {tmp_path / 'g.toml'}" in out
    manifest = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert manifest["arguments"]["gains"]["beta_2"] == 9.69
    assert manifest["arguments"]["gains"]["beta_1"] == 6.5
    assert manifest["arguments"]["params"]["resolved"]["gains"]["beta_1"] == 6.5
