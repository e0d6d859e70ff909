import subprocess
import sys

from lsffc_cosim.cli.main import main


def test_help_lists_commands(capsys):
    try:
        main(["--help"])
    except SystemExit as exc:
        assert exc.code == 0
    out = capsys.readouterr().out
    assert "lsffc-cosim" in out


def test_no_command_is_usage_error():
    assert main([]) == 2


def test_console_script_runs():
    r = subprocess.run([sys.executable, "-m", "lsffc_cosim.cli.main", "--help"], capture_output=True, text=True)
    assert r.returncode == 0


def test_version_is_the_installed_distribution_version(capsys):
    from importlib.metadata import version

    import pytest
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"lsffc-cosim {version('lsffc-cosim')}"
