"""The set-up command: supported Pythons, the pip commands it builds, its idempotence."""
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from pedphone_lib import install

ROOT = Path(__file__).resolve().parents[1]


def _pip_commands(commands):
    """The pip commands, the landmark lock's aside (it has its own tests)."""
    return [c for c in commands if c[1:4] == ["-m", "pip", "install"] and not _is_landmark_step(c)]


def _is_landmark_step(cmd):
    return cmd[-1].endswith(install.LANDMARK_LOCK)


def test_default_build_never_names_the_cpu_index():
    commands = install.install_commands("/v/bin/python", ROOT, torch="default", platform="linux")
    assert not any("--index-url" in c or "--extra-index-url" in c for c in commands)
    assert not any(a.startswith("torch") for c in commands for a in c)
    lock, editable = _pip_commands(commands)
    assert lock[-2:] == ["-r", str(ROOT / "environment.lock")]
    assert editable[-2:] == ["-e", str(ROOT)] and "--no-deps" in editable
    assert commands[-1][1:4] == ["-m", "ipykernel", "install"] and "pedphone" in commands[-1]
    assert all(c[0] == "/v/bin/python" for c in commands)
    # the kernel's torch threads sleep when idle instead of spinning
    kernel = commands[-1]
    assert kernel[kernel.index("--env") + 1:kernel.index("--env") + 3] == ["OMP_WAIT_POLICY", "PASSIVE"]


def test_cpu_build_installs_the_pinned_torch_from_the_cpu_index_first():
    pin = install.pinned_version(ROOT / "environment.lock", "torch")
    assert re.fullmatch(r"\d+\.\d+\.\d+", pin)
    commands = install.install_commands("/v/bin/python", ROOT, torch="cpu", platform="linux")
    torch_cmd, lock, editable = _pip_commands(commands)
    i = torch_cmd.index("--index-url")
    assert torch_cmd[i + 1] == "https://download.pytorch.org/whl/cpu"
    # Alone and with the CPU label, so a CUDA build already there is replaced and torch's own
    # requirements come from the lock file at their pinned versions.
    assert torch_cmd[-1] == f"torch=={pin}+cpu" and "--no-deps" in torch_cmd
    assert lock[-2:] == ["-r", str(ROOT / "environment.lock")] and "--index-url" not in lock
    # The CPU index's macOS wheels carry no local label.
    mac = install.install_commands("/v/bin/python", ROOT, torch="cpu", platform="darwin")
    assert _pip_commands(mac)[0][-1] == f"torch=={pin}"


def test_unknown_torch_build_and_missing_pin_are_named(tmp_path):
    with pytest.raises(install.SetupError, match=r"'cuda' is not one of \['cpu', 'default'\]"):
        install.install_commands("py", ROOT, torch="cuda")
    (tmp_path / "environment.lock").write_text("numpy==2.4.6\n# torch==1.0\n")
    with pytest.raises(install.SetupError, match=r"environment.lock: no pin .* for 'torch'"):
        install.install_commands("py", tmp_path, torch="cpu")


def test_pins_are_read_with_normalised_names_markers_and_comments(tmp_path):
    lock = tmp_path / "environment.lock"
    lock.write_text("Typing_Extensions==4.16.0  # why\nzipp==3.1 ; python_version < '3.12'\n")
    assert install.pinned_version(lock, "typing-extensions") == "4.16.0"
    assert install.pinned_version(lock, "ZIPP") == "3.1"


@pytest.mark.parametrize("version", [(3, 10, 13), (3, 14, 0), (2, 7, 18)])
def test_unsupported_python_is_refused_with_the_versions_that_work(version):
    with pytest.raises(install.SetupError, match=r"needs Python 3\.11, 3\.12 or 3\.13; this is Python"):
        install.check_python(version, "/usr/bin/python3")


def test_supported_versions_agree_with_pyproject_and_makefile():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    lowest = min(install.SUPPORTED_PYTHONS)
    assert project["requires-python"] == f">={lowest[0]}.{lowest[1]}"
    for version in install.SUPPORTED_PYTHONS:
        install.check_python((*version, 0))
    makefile = (ROOT / "Makefile").read_text()
    low, high = min(install.SUPPORTED_PYTHONS), max(install.SUPPORTED_PYTHONS)
    assert f"{low} <= sys.version_info[:2] <= {high}" in makefile


def test_venv_python_and_version(tmp_path):
    assert install.venv_python(tmp_path, "win32") == tmp_path / "Scripts" / "python.exe"
    assert install.venv_python(tmp_path, "linux") == tmp_path / "bin" / "python"
    assert install.venv_version(tmp_path) is None
    (tmp_path / "pyvenv.cfg").write_text("home = /usr/bin\nversion_info = 3.12.1.final.0\n")
    assert install.venv_version(tmp_path) == (3, 12, 1)


def _checkout(tmp_path):
    root = tmp_path / "checkout"
    root.mkdir(parents=True)
    for name in ("environment.lock", install.LANDMARK_LOCK, "pyproject.toml"):
        shutil.copy(ROOT / name, root / name)
    return root


def _fake_venv(venv):
    python = install.venv_python(venv)
    python.parent.mkdir(parents=True)
    python.write_text("")
    (venv / "pyvenv.cfg").write_text(f"version = {'.'.join(map(str, sys.version_info[:3]))}\n")


def test_setup_installs_once_then_only_when_its_inputs_change(tmp_path):
    root = _checkout(tmp_path)
    ran, made, said = [], [], []
    kw = dict(run=ran.append, create_venv=lambda v: (made.append(v), _fake_venv(v)), log=said.append)

    python = install.setup(root, **kw)
    assert made == [root / ".venv"] and python == install.venv_python(root / ".venv")
    assert ran == install.install_commands(python, root, "default")
    stamp = root / ".venv" / install.STAMP_NAME
    assert "torch=default" in stamp.read_text()

    ran.clear()
    install.setup(root, **kw)
    assert ran == [] and made == [root / ".venv"] and "up to date" in said[-1]

    with open(root / "environment.lock", "a") as f:
        f.write("six==1.17.0\n")
    install.setup(root, **kw)
    assert ran == install.install_commands(python, root, "default")

    ran.clear()
    install.setup(root, torch="cpu", **kw)
    assert ran == install.install_commands(python, root, "cpu") and "torch=cpu" in stamp.read_text()
    assert made == [root / ".venv"]  # the environment is kept, only refilled

    # The same environment used from another checkout points its editable install there.
    other = _checkout(tmp_path / "elsewhere")
    ran.clear()
    install.setup(other, venv=root / ".venv", torch="cpu", **kw)
    assert ran == install.install_commands(python, other, "cpu")


def test_setup_refuses_an_environment_of_an_unsupported_python(tmp_path):
    root = _checkout(tmp_path)
    venv = root / ".venv"
    _fake_venv(venv)
    (venv / "pyvenv.cfg").write_text("version = 3.10.13\n")
    with pytest.raises(install.SetupError, match=r"unsupported Python.*Delete .*\.venv"):
        install.setup(root, run=lambda c: None, create_venv=lambda v: None, log=lambda s: None)


def test_setup_outside_a_checkout_is_refused(tmp_path):
    with pytest.raises(install.SetupError, match="not a pedphone checkout"):
        install.setup(tmp_path)


def test_setup_command_runs_before_any_dependency_is_installed(tmp_path):
    # -S hides site-packages: what `python -m pedphone_lib setup` sees on a fresh machine.
    out = subprocess.run(
        [sys.executable, "-S", "-m", "pedphone_lib", "setup", "--dry-run", "--torch", "cpu",
         "--venv", str(tmp_path / "env")],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout
    assert "--index-url https://download.pytorch.org/whl/cpu torch==" in out
    assert f"-r {ROOT / 'environment.lock'}" in out
    assert not (tmp_path / "env").exists()


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_make_passes_torch_to_the_same_setup_command(tmp_path):
    out = subprocess.run(
        ["make", "-n", "setup", "TORCH=cpu", f"VENV={tmp_path / 'env'}"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout
    assert f"-m pedphone_lib setup --venv {tmp_path / 'env'} --torch cpu" in out


@pytest.mark.parametrize("version", [(3, 11, 7), (3, 12, 1)])
def test_landmark_lock_follows_the_main_lock_without_dependencies_on_311_and_312(version):
    for torch in ("default", "cpu"):
        commands = install.install_commands("/v/bin/python", ROOT, torch=torch, platform="linux",
                                            python_version=version)
        steps = [i for i, c in enumerate(commands) if _is_landmark_step(c)]
        assert len(steps) == 1
        i = steps[0]
        main = next(j for j, c in enumerate(commands) if c[-1] == str(ROOT / "environment.lock"))
        editable = next(j for j, c in enumerate(commands) if c[-2:] == ["-e", str(ROOT)])
        assert main < i < editable
        assert "--no-deps" in commands[i] and commands[i][-2:] == ["-r", str(ROOT / install.LANDMARK_LOCK)]
        assert "--index-url" not in commands[i]


def test_no_landmark_step_on_313_and_setup_says_why(tmp_path):
    commands = install.install_commands("/v/bin/python", ROOT, python_version=(3, 13, 0))
    assert not any(_is_landmark_step(c) for c in commands)
    said = []
    root = _checkout(tmp_path)
    venv = root / ".venv"
    _fake_venv(venv)
    (venv / "pyvenv.cfg").write_text("version = 3.13.0\n")
    install.setup(root, dry_run=True, log=said.append)
    assert not any(install.LANDMARK_LOCK in s and "pip install" in s for s in said)
    assert any("landmark models" in s and "not available on Python 3.13" in s for s in said)


def test_landmark_lock_pins_exactly_and_never_names_opencv_contrib():
    lock = ROOT / install.LANDMARK_LOCK
    text = lock.read_text()
    assert install.pinned_version(lock, "mediapipe") == "0.10.14"
    pins = [line.split("#", 1)[0].strip() for line in text.splitlines()]
    pins = [p for p in pins if p]
    assert pins and all("==" in p.split(";")[0] for p in pins)
    names = {p.split("==")[0].strip().lower() for p in pins}
    assert names == {"mediapipe", "absl-py", "flatbuffers", "protobuf"}
    assert int(install.pinned_version(lock, "protobuf").split(".")[0]) < 5
    assert "opencv-contrib-python" not in names
    # what the landmark lock installs is not pinned twice
    main = {line.split("==")[0].strip().lower() for line in (ROOT / "environment.lock").read_text().splitlines()}
    assert not names & main


def test_a_changed_landmark_lock_means_reinstall(tmp_path):
    root = _checkout(tmp_path)
    before = install.setup_digest(root, "cpu", (3, 11))
    with open(root / install.LANDMARK_LOCK, "a") as f:
        f.write("# changed\n")
    assert install.setup_digest(root, "cpu", (3, 11)) != before


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_make_redoes_setup_when_the_landmark_lock_changes():
    rule = next(line for line in (ROOT / "Makefile").read_text().splitlines() if line.startswith("$(STAMP):")
                and "FORCE" not in line)
    assert install.LANDMARK_LOCK in rule.split()


def test_passive_thread_waiting_is_a_default_the_user_can_override():
    from pedphone_lib.device import passive_thread_waiting

    env = {}
    passive_thread_waiting(env)
    assert env == {"OMP_WAIT_POLICY": "PASSIVE"}
    env = {"OMP_WAIT_POLICY": "ACTIVE"}
    passive_thread_waiting(env)
    assert env == {"OMP_WAIT_POLICY": "ACTIVE"}
