"""SecOC on the Python side: the same MAC as firmware/bus/src/secoc.cpp (the first 8 bytes of
AES-128-CMAC under the sender's direction key over data ID (2 bytes LE) | CAN ID (4 bytes LE) |
the payload before the SecOcMac field, the frame's last 8 bytes), through the system's OpenSSL 3
libcrypto (``EVP_Q_mac``, ctypes): no extra package. Direction keys: NIST SP 800-108r1 counter
mode with AES-128-CMAC as PRF, K_sender = CMAC(K, [1]_32 | "MIC SecOC" | 0x00 | sender | [128]_32).

Used by the Python tools that speak for a node (the stand-in controller, test rogues with or
without the key) and by the tests that check the C++ MAC byte for byte.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import functools
import hmac
import os
import stat
from pathlib import Path

MAC_BYTES = 8
MAC_SIGNAL = "SecOcMac"


class SecOcError(ValueError):
    pass


@functools.lru_cache(maxsize=1)
def _libcrypto():
    """libcrypto, loaded and typed once (cmac_aes128 runs for every secured frame)."""
    for name in ("libcrypto.so.3", ctypes.util.find_library("crypto")):
        if name:
            try:
                lib = ctypes.CDLL(name)
                lib.EVP_Q_mac.restype = ctypes.c_void_p
                lib.EVP_Q_mac.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p,
                                          ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t, ctypes.c_char_p,
                                          ctypes.c_size_t, ctypes.c_char_p, ctypes.c_size_t,
                                          ctypes.POINTER(ctypes.c_size_t)]
                return lib
            except (OSError, AttributeError):
                continue
    raise SecOcError("OpenSSL 3 libcrypto (EVP_Q_mac) not found")


def cmac_aes128(key: bytes, data: bytes) -> bytes:
    lib = _libcrypto()
    out = ctypes.create_string_buffer(16)
    n = ctypes.c_size_t(0)
    r = lib.EVP_Q_mac(None, b"CMAC", None, b"AES-128-CBC", None, key, len(key), data, len(data), out, 16,
                      ctypes.byref(n))
    if not r or n.value != 16:
        raise SecOcError("EVP_Q_mac (AES-128 CMAC) failed")
    return out.raw


def load_key_file(path: str | os.PathLike) -> bytes:
    """The checks of SecOc::load_key_file: regular file, mode 0600 or stricter, 32 hex digits."""
    p = Path(path)
    where = f"SecOC key file {p}: "
    try:
        st = p.stat()
    except OSError as e:
        raise SecOcError(where + e.strerror) from None
    if not stat.S_ISREG(st.st_mode):
        raise SecOcError(where + "not a regular file")
    if st.st_mode & 0o077:
        raise SecOcError(where + f"mode {stat.S_IMODE(st.st_mode):04o} gives group or others access (chmod 600)")
    text = "".join(p.read_text(errors="replace").split())
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(text) != 32 or len(key) != 16:
        raise SecOcError(where + "expected exactly 32 hexadecimal digits (a 128-bit key: openssl rand -hex 16)")
    return key


def write_key_file(path: str | os.PathLike, key: bytes | None = None) -> Path:
    """A new key file (mode 0600 from creation on); a random key unless one is given."""
    p = Path(path)
    key = key if key is not None else os.urandom(16)
    fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(key.hex() + "\n")
    os.chmod(p, 0o600)
    return p


KDF_LABEL = b"MIC SecOC"


def direction_key(key: bytes, sender: str) -> bytes:
    """The key of the frames `sender` ("CONTROLLER" or "PLANT") signs (SP 800-108r1, counter mode)."""
    return cmac_aes128(key, (1).to_bytes(4, "big") + KDF_LABEL + b"\0" + sender.encode() + (128).to_bytes(4, "big"))


class SecOc:
    """MAC of every frame of a database (mic_sffr.bus.Database), per direction."""

    def __init__(self, database, key: bytes):
        if len(key) != 16:
            raise SecOcError("the SecOC key has 16 bytes")
        self.key = key
        keys = {n: direction_key(key, n) for n in ("CONTROLLER", "PLANT")}
        self.offsets = {}
        for spec in database.specs:
            sig = next((s for s in spec.message.signals if s.name == MAC_SIGNAL), None)
            if sig is not None:
                self.offsets[spec.frame_id] = (sig.start // 8, spec.data_id, spec.length, keys[spec.sender])

    def mac(self, frame_id: int, data: bytes) -> bytes:
        off, data_id, _, key = self.offsets[frame_id]
        head = data_id.to_bytes(2, "little") + frame_id.to_bytes(4, "little")
        return cmac_aes128(key, head + bytes(data[:off]))[:MAC_BYTES]

    def sign(self, frame_id: int, data: bytearray) -> bytearray:
        """Writes the MAC into a secured frame's field (E2E already applied); others unchanged."""
        if frame_id in self.offsets:
            off = self.offsets[frame_id][0]
            data[off:off + MAC_BYTES] = self.mac(frame_id, data)
        return data

    def verify_and_strip(self, frame_id: int, data: bytes) -> bytes | None:
        """The payload with its MAC field zeroed when the MAC is right (E2E then sees what the
        sender protected); None when it is wrong. Unsecured IDs: unchanged."""
        if frame_id not in self.offsets:
            return bytes(data)
        off, _, length, _ = self.offsets[frame_id]
        if len(data) != length or not hmac.compare_digest(self.mac(frame_id, data), bytes(data[off:off + MAC_BYTES])):
            return None
        out = bytearray(data)
        out[off:off + MAC_BYTES] = bytes(MAC_BYTES)
        return bytes(out)
