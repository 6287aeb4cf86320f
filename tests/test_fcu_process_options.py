"""The FCU process (sil/fcu/fcu_main.c) reads its command line strictly: a port, a flag or a list that is not
what the option takes is refused in one line with exit code 2, never read as 0 (atoi would make `--hil abc`
port 0, any free port) or as the digits it starts with."""

import subprocess

import pytest

from sil_support import built


@pytest.fixture(scope="module")
def exe():
    return str(built().exe)


@pytest.mark.parametrize("args,what", [
    (["--hil", "abc"], "--hil PORT"), (["--hil", "12x"], "--hil PORT"), (["--hil", ""], "--hil PORT"),
    (["--hil", "70000"], "--hil PORT"), (["--hil", "-1"], "--hil PORT"), (["--gcs", "0x10"], "--gcs PORT"),
    (["--gcs-out", "0"], "--gcs-out PORT"), (["--gcs-out", "9" * 30], "--gcs-out PORT"),
    (["--adapt", "2"], "--adapt"), (["--adapt", "yes"], "--adapt"), (["--u-trim", "1,2"], "--u-trim"),
    (["--phi-cmd", "x"], "--phi-cmd"), (["--hil"], "option without a value"), (["--bogus", "1"], "unknown option"),
])
def test_a_bad_option_value_is_one_line_and_exit_2(exe, args, what):
    p = subprocess.run([exe, "--gcs", "0", *args] if args[0] != "--gcs" else [exe, *args], capture_output=True,
                       text=True, timeout=10)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and what in p.stderr and not p.stdout, (args, p.stderr)


def test_good_options_start_the_process_and_it_says_its_ports(exe):
    p = subprocess.Popen([exe, "--hil", "0", "--gcs", "0", "--adapt", "1", "--u-trim", "1.5,0,-0.5"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = p.stdout.readline().split()
        assert line[:2] == ["fcu_sil", "ready"] and all(0 < int(v) < 65536 for v in line[2:]), line
    finally:
        p.kill()
        p.wait()
