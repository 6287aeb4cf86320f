"""The outside tools the tests drive, found on PATH as a user has them; a missing one fails the test with the
line that installs it (never a skip).

Not a test module; imported by the tests that run a tool.
"""

from __future__ import annotations

import shutil

import pytest

# tool -> the Debian package that provides it (each is in the Makefile's DEBS_TEST, which `make test` installs)
PACKAGES = {
    "gcc": "gcc", "nm": "binutils", "make": "make", "cmake": "cmake",
    "arm-none-eabi-gcc": "gcc-arm-none-eabi", "arm-none-eabi-nm": "gcc-arm-none-eabi",
    "arm-none-eabi-size": "gcc-arm-none-eabi", "arm-none-eabi-objdump": "gcc-arm-none-eabi",
    "qemu-system-arm": "qemu-system-arm", "chromium": "chromium", "clang": "clang", "valgrind": "valgrind",
}


def need(*names: str) -> list[str]:
    """The paths of these tools on PATH; the test fails, naming the install line, if one is missing."""
    found = []
    for name in names:
        path = shutil.which(name)
        if path is None:
            pkg = PACKAGES.get(name, name)
            pytest.fail(f"{name} is not on PATH: `make test` installs it (Debian package {pkg}); by hand: "
                        f"sudo apt-get install -y {pkg}", pytrace=False)
        found.append(path)
    return found
