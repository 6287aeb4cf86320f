"""MAVLink 2 message signing keys of the FCU's ground links.

A key is 32 bytes. A key file holds either the key as 64 hex digits, or a passphrase: one word of printable
ASCII, which becomes the key as MAVProxy's ``signing setup PASSPHRASE`` and ``signing key PASSPHRASE`` make it,
the SHA-256 of the passphrase's bytes, so that the same word typed at MAVProxy's prompt signs for the same
FCU. White space around the content is ignored. There is no default key: without a key file the links do not
sign (sil/README.md, "Message signing").
"""

from __future__ import annotations

import hashlib
import re
import string
import time
from pathlib import Path

from generator.errors import CrmgenError

KEY_LEN = 32
_HEX_KEY = re.compile(r"[0-9A-Fa-f]{64}")
_PASSPHRASE_CHARS = set(string.printable) - set(string.whitespace)


class SigningKeyError(CrmgenError, ValueError):
    """A key file that is missing, unreadable, or holds neither a key nor a passphrase."""


EPOCH_UNIX_S = 1420070400   # MAVLink 2 signing's epoch, 2015-01-01 00:00:00 GMT


def wall_clock_stamp() -> int:
    """The signing time stamp of now by the wall clock: 10 us units since 2015-01-01 GMT."""
    return max(0, int((time.time() - EPOCH_UNIX_S) * 100_000))


def passphrase_key(passphrase: str) -> bytes:
    """The key of a passphrase, as MAVProxy's signing module derives it: SHA-256 of its ASCII bytes."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def key_from_text(text: str, where: str) -> bytes:
    """The key a key file's ``text`` gives (64 hex digits, or a passphrase); ``where`` names it in errors."""
    t = text.strip()
    if _HEX_KEY.fullmatch(t):
        key = bytes.fromhex(t)
    elif t and set(t) <= _PASSPHRASE_CHARS:
        key = passphrase_key(t)
    else:
        raise SigningKeyError(f"{where}: expected a signing key as 64 hex digits or a passphrase (one word of "
                              f"printable ASCII, as MAVProxy's `signing setup` takes it)")
    if key == bytes(KEY_LEN):
        # SETUP_SIGNING's all-zero key means "signing off" in MAVLink; as a key it would sign for anyone
        raise SigningKeyError(f"{where}: the all-zero key is not a key (MAVLink reads it as signing off)")
    return key


def load_key(path: str | Path) -> bytes:
    """The 32-byte key of the key file ``path``; SigningKeyError (one line, naming the file) if it has none."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"{p}: cannot read the signing key file ({exc.strerror or exc})") from None
    if len(raw) > 4096:
        raise SigningKeyError(f"{p}: not a signing key file (over 4096 bytes)")
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        raise SigningKeyError(f"{p}: expected a signing key as 64 hex digits or an ASCII passphrase, got "
                              f"bytes that are not ASCII") from None
    return key_from_text(text, str(p))
