"""pybullet's C output kept off softsim's streams: no build banner, nothing on stdout."""

import subprocess
import sys


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=120)


def test_importing_softsim_before_pybullet_prints_no_banner():
    quiet = _run("-c", "import softsim.physics.engine, pybullet; print(pybullet.__name__)")
    assert quiet.returncode == 0, quiet.stderr
    assert (quiet.stdout, quiet.stderr) == ("pybullet\n", "")
    plain = _run("-c", "import pybullet")  # pybullet on its own does print it, so the test can fail
    assert "pybullet build time" in plain.stderr


def test_a_command_error_is_the_only_line_on_stderr(tmp_path):
    missing = tmp_path / "missing.yaml"
    run = _run("-m", "softsim.cli.main", "run", str(missing))
    assert run.returncode == 2
    assert run.stdout == ""
    assert run.stderr == f"error: {missing}: file does not exist\n"


def test_silenced_descriptor_drops_c_output_and_keeps_what_comes_after(capfd):
    import ctypes

    from softsim.quiet_output import STDERR_FD, silenced

    libc = ctypes.CDLL(None)
    with silenced(STDERR_FD):
        libc.write(STDERR_FD, b"from C\n", 7)
    print("after", file=sys.stderr)
    assert capfd.readouterr().err == "after\n"
